"""The simulated LDS-01: the numpy scanner against pymunk's own ray queries, beam by beam, in
real worlds; the blind zone, the range limit, the horizon, seeded noise and the messages."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from hsi.config import LidarConfig, WorldConfig, load_world
from hsi.messages import Scan, ScanBatch
from hsi.world.lidar import Lidar
from hsi.world.sim import World

N = 30
WORLDS = ["testbed1", "testbed3", "gate", "field"]


def world_of(name: str, n: int = N) -> World:
    """``name`` with ``n`` robots, reset. The testbeds' start line holds three robots 0.6 m or
    more apart: 30 stand in a grid of 10 columns 0.24 m apart (3 cm between bodies)."""
    cfg = load_world(name)
    if name.startswith("testbed"):
        swarm = cfg.swarm.model_dump() | {"count": n, "formation": "grid", "columns": 10, "spacing": 0.24, "min_spacing": 0.24}
        cfg = WorldConfig.model_validate(cfg.model_dump() | {"swarm": swarm})
    else:
        cfg = load_world(name, robots=n)
    world = World(cfg)
    world.reset(seed=0)
    return world


def scatter(world: World, seed: int) -> np.ndarray:
    """Seeded random poses of every robot of ``world`` inside the arena, bodies apart by at least
    0.1 mm: a third pressed against a wall or the boundary (0.1 to 5 mm away), a third beside
    another robot (the same gaps), the rest anywhere; headings uniform."""
    rng = np.random.default_rng(seed)
    r, L, W = world.cfg.robot.radius, world.cfg.length, world.cfg.width
    walls = world.boxes

    def gap_to_walls(p: np.ndarray) -> float:
        gaps = [p[0] - r, p[1] - r, L - p[0] - r, W - p[1] - r]
        for x0, y0, x1, y1 in walls:
            gaps.append(math.hypot(max(x0 - p[0], 0, p[0] - x1), max(y0 - p[1], 0, p[1] - y1)) - r)
        return min(gaps)

    placed: list[np.ndarray] = []
    while len(placed) < world.n:
        p = rng.uniform([r, r], [L - r, W - r])
        g = rng.uniform(1e-4, 5e-3)
        kind = rng.integers(3)
        if kind == 0:  # against a wall's face or the boundary
            if len(walls) and rng.random() < 0.5:
                x0, y0, x1, y1 = walls[rng.integers(len(walls))]
                p = np.array([x0 - r - g if rng.random() < 0.5 else x1 + r + g, rng.uniform(y0, y1)])
            else:
                axis = rng.integers(2)
                p[axis] = r + g if rng.random() < 0.5 else (L, W)[axis] - r - g
        elif kind == 1 and placed:  # beside another robot
            a = rng.uniform(0, 2 * math.pi)
            p = placed[rng.integers(len(placed))] + (2 * r + g) * np.array([math.cos(a), math.sin(a)])
        if gap_to_walls(p) < 1e-4 or any(np.hypot(*(p - q)) < 2 * r + 1e-4 for q in placed):
            continue
        placed.append(p)
    poses = np.column_stack([np.array(placed), rng.uniform(-math.pi, math.pi, world.n)])
    assert world.measure_clearance(poses) > 0  # the world's own measure: nothing overlaps
    return poses


def assert_same(a: np.ndarray, b: np.ndarray) -> None:
    """Beam by beam within 1e-5 m, a return and no return never mixed."""
    assert a.shape == b.shape and a.dtype == np.float32
    assert np.array_equal(a == 0, b == 0), f"{int(((a == 0) != (b == 0)).sum())} beams disagree on a return"
    assert np.abs(a.astype(float) - b).max() <= 1e-5


# -- the numpy scanner is pymunk's geometry ------------------------------------------------------
@pytest.mark.parametrize("name", WORLDS)
def test_numpy_equals_pymunk_at_the_start_poses(name):
    world = world_of(name)
    lidar = Lidar(world, world.cfg.robot.lidar)
    poses = world.poses()
    ours = lidar.ranges(poses, noise=False)
    assert ours.shape == (N, 360) and (ours > 0).mean() > 0.1
    assert_same(ours, lidar.ranges_pymunk(poses, noise=False))


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("name", WORLDS)
def test_numpy_equals_pymunk_at_random_poses(name, seed):
    world = world_of(name)
    lidar = Lidar(world, world.cfg.robot.lidar)
    poses = scatter(world, seed)
    ours = lidar.ranges(poses, noise=False)
    assert_same(ours, lidar.ranges_pymunk(poses, noise=False))
    # robots pressed against things: beams that start in the blind zone read 0.0
    assert ((ours > 0) & (ours < world.cfg.robot.lidar.range_min)).sum() == 0
    near = lidar.ranges(poses, noise=False, horizon=0.6)
    assert_same(near, lidar.ranges_pymunk(poses, noise=False, horizon=0.6))


def test_a_wide_blind_zone_shows_the_same_geometry():
    """With range_min 1 cm every nearby body is read, not hidden: the same, beam by beam."""
    world = world_of("gate")
    lidar = Lidar(world, LidarConfig(range_min=0.01))
    poses = scatter(world, 3)
    ours = lidar.ranges(poses, noise=False)
    assert (ours[(ours > 0)] < 0.12).sum() > 20  # returns from within a few mm of the body
    assert_same(ours, lidar.ranges_pymunk(poses, noise=False))


@pytest.mark.parametrize("cfg", [
    LidarConfig(beams=90, angle_min=-math.pi / 4, angle_increment=math.pi / 180),  # a quarter, ahead
    LidarConfig(beams=1000, angle_min=0.3, angle_increment=2 * math.pi / 999.5),  # a little over a revolution
    LidarConfig(beams=720, angle_min=-3.0, angle_increment=math.pi / 180),  # two revolutions
    LidarConfig(beams=37, angle_min=1.0, angle_increment=0.3),  # beams 17 degrees apart
], ids=["quarter", "over-one", "two-turns", "sparse"])
def test_any_fan_of_beams_shows_the_same_geometry(cfg):
    world = world_of("gate")
    lidar = Lidar(world, cfg)
    poses = scatter(world, 6)
    ours = lidar.ranges(poses, noise=False)
    assert ours.shape == (N, cfg.beams) and (ours > 0).mean() > 0.1
    assert_same(ours, lidar.ranges_pymunk(poses, noise=False))


@pytest.mark.parametrize("cfg", [
    LidarConfig(),
    LidarConfig(beams=1000, angle_min=0.3, angle_increment=2 * math.pi / 999.5),  # a little over a revolution
    LidarConfig(beams=720, angle_min=-3.0, angle_increment=math.pi / 180),  # two revolutions
    LidarConfig(beams=37, angle_min=1.0, angle_increment=0.3),  # beams 17 degrees apart
    LidarConfig(range_min=0.01, noise_m=0.05, noise_knee_m=0.2),  # near bodies read, much noise on both sides of the knee
], ids=["lds-01", "over-one", "two-turns", "sparse", "noisy"])
@pytest.mark.parametrize("name", WORLDS)
def test_the_compiled_scan_is_the_numpy_scan_bit_for_bit(name, cfg):
    """Seeded random poses (bodies pressed against walls and each other), every horizon, subsets,
    noise on and off: the compiled path's returns are numpy's, bit for bit, draw for draw."""
    world = world_of(name)
    compiled, numpy_path = Lidar(world, cfg, seed=2), Lidar(world, cfg, seed=2)
    compiled.compiled, numpy_path.compiled_from = True, 10**9
    looked = 0
    for seed in range(3):
        poses = scatter(world, 10 + seed)
        for horizon in (None, 0.6, 0.2):
            for subset in (None, np.array([29, 0, 7, 7]), np.zeros(0, dtype=int)):
                for noise in (True, False):
                    compiled._room = 1 if noise else compiled._room  # (too little room: tried again with more, the same readings)
                    a = compiled.returns(poses, subset, horizon=horizon, noise=noise)
                    b = numpy_path.returns(poses, subset, horizon=horizon, noise=noise)
                    assert np.array_equal(a[0], b[0]) and a[0].dtype == b[0].dtype and a[1].tobytes() == b[1].tobytes()
                    looked += len(a[0])
    assert looked > 1000


def test_scans_turn_compiled_when_what_is_left_of_the_run_wins_back_loading_numba(monkeypatch):
    """Small scans stay on numpy however many. A big one turns the scanner compiled when the
    scans left would save more than loading numba costs (`LOAD_S`), else not; with no bound on
    the scans left, once the numpy scans have cost that much. Then every scan is compiled."""
    from hsi.world.lidar import LOAD_S, SPEEDUP

    world = world_of("field", 300)
    numpy_calls = []
    numpy_returns = Lidar.returns_numpy
    monkeypatch.setattr(Lidar, "returns_numpy", lambda self, *a, **k: numpy_calls.append(1) or numpy_returns(self, *a, **k))
    lidar = Lidar(world, world.cfg.robot.lidar, seed=1)
    lidar.scans_left = 10**9
    for _ in range(3):
        lidar.returns(world.poses(), np.arange(10))
    assert len(numpy_calls) == 3 and not lidar.compiled
    lidar.returns(world.poses())  # 300 scanners, and a long run left: compiled from the next scan on
    assert len(numpy_calls) == 4 and lidar.compiled and lidar.numpy_s > 0
    flat, _ = lidar.returns(world.poses())
    lidar.returns(world.poses(), np.arange(10))
    assert len(numpy_calls) == 4 and len(flat) > 300  # (every robot of the block sees a neighbour)
    assert lidar.compile_when(LOAD_S) and lidar.compile_when(1e-8 * LOAD_S)
    lidar.scans_left = 10  # ten scans left: only if each would save a tenth of the load
    assert lidar.compile_when(LOAD_S / 10 / (1 - 1 / SPEEDUP) * 1.01) and not lidar.compile_when(LOAD_S / 10 / (1 - 1 / SPEEDUP) * 0.99)
    lidar.scans_left, lidar.numpy_s = None, 0.0  # no bound: once numpy has cost the load
    assert not lidar.compile_when(0.1)
    lidar.numpy_s = LOAD_S
    assert lidar.compile_when(0.1)


def test_without_numba_every_scan_stays_on_numpy(monkeypatch):
    """A robot's Raspberry Pi need not install numba (the ``sim`` extra): then a scanner that
    would turn compiled scans on numpy, the same readings, whatever the run has left."""
    import hsi.world.lidar as lidar_module

    monkeypatch.setattr(lidar_module, "can_compile", lambda: False)
    world = world_of("field", 300)
    numpy_calls = []
    numpy_returns = Lidar.returns_numpy
    monkeypatch.setattr(Lidar, "returns_numpy", lambda self, *a, **k: numpy_calls.append(1) or numpy_returns(self, *a, **k))
    lidar = Lidar(world, world.cfg.robot.lidar, seed=1)
    lidar.scans_left = 10**9  # (with numba: compiled after the first big scan)
    for _ in range(3):
        lidar.returns(world.poses())
    assert len(numpy_calls) == 3 and not lidar.compiled


def test_the_reference_casts_in_a_copy_of_the_worlds_own_space():
    """The reference's shapes are the world's: its ranges equal queries in the world's own space
    (at the world's poses, the robot's own body skipped by hand), and the world is left as it was."""
    world = world_of("testbed1")
    lidar = Lidar(world, LidarConfig(range_min=0.01))
    poses = world.poses()
    filters = [s.filter for s in world.space.shapes]
    ref = lidar.ranges_pymunk(poses, robots=[0, 17], noise=False)
    for row, i in enumerate([0, 17]):
        x, y, theta = poses[i]
        for k in range(0, 360, 7):
            a = theta + k * 2 * math.pi / 360
            hits = world.space.segment_query((x, y), (x + 3.5 * math.cos(a), y + 3.5 * math.sin(a)), 0, pymunk.ShapeFilter())
            alphas = [h.alpha for h in hits if getattr(h.shape, "robot", None) != i]
            assert ref[row, k] == pytest.approx(3.5 * min(alphas) if alphas else 0.0, abs=1e-6)
    assert [s.filter for s in world.space.shapes] == filters
    assert np.array_equal(world.poses(), poses)


def test_the_boxes_are_the_walls_and_the_boundary():
    world = world_of("testbed1")
    boxes = {tuple(b) for b in Lidar(world, world.cfg.robot.lidar).boxes}
    L, W, t = world.cfg.length, world.cfg.width, 0.2
    boundary = {(-t, -t, L + t, 0), (-t, W, L + t, W + t), (-t, 0, 0, W), (L, 0, L + t, W)}
    assert boxes == {tuple(b) for b in world.boxes} | boundary


# -- what the scanner reads ------------------------------------------------------------------------
def alone(x: float, y: float, theta: float = 0.0, cfg: LidarConfig = LidarConfig()) -> tuple[Lidar, np.ndarray]:
    """testbed3 (2.5 x 2.5 m, a wall at x = 1.5) with robot 0 at (x, y, theta) and the other two
    parked in the far corners."""
    world = World(load_world("testbed3"))
    world.reset(seed=0)
    poses = np.array([[x, y, theta], [2.3, 0.2, 0.0], [2.3, 2.3, 0.0]])
    return Lidar(world, cfg), poses


def test_the_own_body_is_not_seen():
    lidar, poses = alone(0.5, 1.25, cfg=LidarConfig(range_min=0.01))  # a blind zone smaller than the body
    ranges = lidar.ranges(poses, robots=[0], noise=False)[0]
    assert ranges.min() > 0.4  # the nearest thing is the boundary 0.5 m behind, not the body at 0.105
    assert ranges[180] == pytest.approx(0.5, abs=1e-6)  # beam 180 looks along -x at the boundary x = 0
    assert ranges[90] == pytest.approx(1.25, abs=1e-6) and ranges[270] == pytest.approx(1.25, abs=1e-6)
    assert ranges[0] == pytest.approx(2.0, abs=1e-6)  # through the wall's opening to the boundary x = 2.5
    assert np.array_equal(ranges, lidar.ranges_pymunk(poses, robots=[0], noise=False)[0])


def test_the_blind_zone_reads_zero_and_hides_what_is_behind():
    r = 0.105
    lidar, poses = alone(0.11, 1.25, theta=math.pi)  # facing the boundary x = 0, 0.11 m away (< range_min 0.12)
    poses[1] = [0.11, 1.25 + 2 * r + 0.005, 0.0]  # a robot beside it (+y: beam 270), its body 0.11 m from the centre
    ranges = lidar.ranges(poses, robots=[0], noise=False)[0]
    assert ranges[0] == 0.0  # the boundary ahead
    assert ranges[270] == 0.0  # the robot beside it, and the boundary 1.03 m behind that robot is hidden
    wide, _ = alone(0.11, 1.25, cfg=LidarConfig(range_min=0.05))
    seen = wide.ranges(poses, robots=[0], noise=False)[0]
    assert seen[0] == pytest.approx(0.11, abs=1e-6) and seen[270] == pytest.approx(0.11, abs=1e-6)
    assert np.array_equal(ranges, lidar.ranges_pymunk(poses, robots=[0], noise=False)[0])


def test_beyond_the_maximum_range_reads_zero():
    world = World(load_world("field", robots=1))  # an open field, 8 m long
    world.reset(seed=0)
    lidar, L = Lidar(world, world.cfg.robot.lidar), world.cfg.length
    for d, expected in [(3.499, 3.499), (3.501, 0.0)]:
        poses = np.array([[L - d, world.cfg.width / 2, 0.0]])
        ahead = lidar.ranges(poses, noise=False)[0, 0]  # beam 0: the boundary x = L, d away
        assert ahead == pytest.approx(expected, abs=1e-6)
        assert lidar.ranges_pymunk(poses, noise=False)[0, 0] == pytest.approx(ahead, abs=1e-6)
        assert lidar.ranges(poses, noise=False, horizon=3.0)[0, 0] == 0.0


def test_a_horizon_keeps_the_near_returns_and_cuts_the_rest():
    world = world_of("gate")
    lidar = Lidar(world, world.cfg.robot.lidar)
    poses = scatter(world, 4)
    full = lidar.ranges(poses, noise=False)
    for horizon in (0.3, 0.6, 1.0):
        near = lidar.ranges(poses, noise=False, horizon=horizon)
        inside = full <= horizon  # (with the blind zone's and no return's 0.0)
        assert np.array_equal(near[inside], full[inside]) and not near[~inside].any()
        assert (near > 0).sum() > 100
    with pytest.raises(ValueError, match="horizon"):
        lidar.ranges(poses, horizon=3.6)
    with pytest.raises(ValueError, match="horizon"):
        lidar.ranges(poses, horizon=0.0)


def test_a_subset_of_robots_sees_every_robot():
    world = world_of("field")
    lidar = Lidar(world, world.cfg.robot.lidar)
    poses = scatter(world, 5)
    full = lidar.ranges(poses, noise=False)
    assert np.array_equal(lidar.ranges(poses, robots=np.array([7, 2, 7]), noise=False), full[[7, 2, 7]])
    assert lidar.ranges(poses, robots=[], noise=False).shape == (0, 360)


def test_scanning_follows_the_world_through_a_reset():
    world = world_of("testbed3")
    lidar = Lidar(world, world.cfg.robot.lidar)
    before = lidar.ranges(world.poses(), noise=False)
    poses = world.reset(seed=9)  # a new space, new start jitter
    after = lidar.ranges(poses, noise=False)
    assert not np.array_equal(before, after)
    assert_same(after, lidar.ranges_pymunk(poses, noise=False))
    world.close()
    with pytest.raises(RuntimeError, match="reset"):
        lidar.ranges(poses)


def test_bad_arguments_are_refused():
    world = world_of("testbed3")
    lidar = Lidar(world, world.cfg.robot.lidar)
    with pytest.raises(ValueError, match=r"shape \(30, 3\)"):
        lidar.ranges(np.zeros((29, 3)))
    with pytest.raises(ValueError, match="0..29"):
        lidar.ranges(world.poses(), robots=[30])
    with pytest.raises(ValueError, match="finite"):
        lidar.ranges(np.full((30, 3), np.nan))


# -- noise -----------------------------------------------------------------------------------------
def test_noise_is_seeded():
    world = world_of("gate")
    poses = world.poses()
    a, b, c = (Lidar(world, world.cfg.robot.lidar, seed=s) for s in (7, 7, 8))
    first = a.ranges(poses)
    assert np.array_equal(first, b.ranges(poses))  # same seed, same calls: same ranges
    assert np.array_equal(a.ranges(poses), b.ranges(poses))
    assert not np.array_equal(first, c.ranges(poses))
    assert not np.array_equal(first, a.ranges(poses))  # each scan draws afresh
    exact = a.ranges(poses, noise=False)
    assert not first[exact == 0].any()  # noise on the returns only


def test_noise_has_the_configured_spread():
    """Residuals over the returns of 40 scans, divided by the configured std, have mean 0 and
    std 1 within 0.05: about 15 standard errors for ~40 000 residuals on either side of the knee,
    and the draws are seeded, so it cannot flake."""
    world = world_of("testbed3")
    cfg = world.cfg.robot.lidar
    lidar = Lidar(world, cfg, seed=11)
    poses = world.poses()
    exact = lidar.ranges(poses, noise=False).astype(float)
    use = (exact > cfg.range_min + 0.1) & (exact < cfg.range_max - 0.2)  # far from the limits: never cut
    std = np.where(exact <= cfg.noise_knee_m, cfg.noise_m, cfg.noise_fraction * exact)
    z = np.stack([(lidar.ranges(poses) - exact) / std for _ in range(40)])[:, use]
    for side in (exact[use] <= cfg.noise_knee_m, exact[use] > cfg.noise_knee_m):
        s = z[:, side].ravel()
        assert len(s) > 20_000
        assert abs(s.mean()) < 0.05 and abs(s.std() - 1) < 0.05


# -- messages --------------------------------------------------------------------------------------
def test_a_scan_and_a_batch_round_trip_through_json():
    world = world_of("gate")
    cfg = world.cfg.robot.lidar
    lidar = Lidar(world, cfg, seed=0)
    ranges = lidar.ranges(world.poses())
    scan = lidar.to_scan(4, 12.5, ranges[4])
    assert (scan.robot, scan.stamp, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max) == (
        4, 12.5, cfg.angle_min, cfg.angle_increment, cfg.range_min, cfg.range_max)
    again = Scan.model_validate_json(scan.encode(), strict=True)
    assert again == scan and np.array_equal(again.array, ranges[4])
    every = lidar.to_scans(12.5, ranges, range_max=1.0)  # every robot's at once: the same messages
    assert every == [lidar.to_scan(i, 12.5, ranges[i], range_max=1.0) for i in range(world.n)]
    assert all(Scan.model_validate_json(s.encode(), strict=True) == s for s in every)
    robots = np.arange(3, 9)
    batch = lidar.to_batch(robots, 12.5, ranges[robots])
    again = ScanBatch.model_validate_json(batch.encode(), strict=True)
    assert again == batch and again.robot == list(range(3, 9)) and np.array_equal(again.array, ranges[robots])
    assert scan == Scan.model_validate(scan.model_dump())  # (built without a second check: what a check gives)
    assert lidar.to_scan(4, 12.5, ranges[4], range_max=1.0).range_max == 1.0
    flat, r = lidar.returns(world.poses())
    sparse = lidar.to_sparse_batch(np.arange(world.n), 12.5, flat, r, range_max=0.6)
    again = ScanBatch.model_validate_json(sparse.encode(), strict=True)
    assert again == sparse and again.range_max == 0.6 and len(again.ranges) == 4 * len(flat)
    entry, beam, rho = again.returns
    assert np.array_equal(entry * cfg.beams + beam, flat) and rho.tobytes() == r.tobytes()
    assert again.array.shape == (world.n, cfg.beams) and (again.array > 0).sum() == len(flat)
    dense_entry, dense_beam, dense_rho = batch.returns  # a dense batch names its returns the same way
    assert np.array_equal(dense_entry * cfg.beams + dense_beam, np.flatnonzero(ranges[robots]))
    with pytest.raises(ValueError, match="ascend"):
        ScanBatch(robot=[0, 1], stamp=0.0, beams=360, ranges=np.ones(2, "<f4").tobytes(), index=np.array([5, 5], "<u4").tobytes())
    with pytest.raises(ValueError, match="ascend"):
        ScanBatch(robot=[0, 1], stamp=0.0, beams=360, ranges=np.ones(1, "<f4").tobytes(), index=np.array([720], "<u4").tobytes())
    with pytest.raises(ValueError, match="one uint32"):
        ScanBatch(robot=[0, 1], stamp=0.0, beams=360, ranges=np.ones(2, "<f4").tobytes(), index=np.array([5], "<u4").tobytes())
    with pytest.raises(ValueError, match="360 beams"):
        lidar.to_scan(0, 0.0, ranges[0][:359])
    with pytest.raises(ValueError, match="shape"):
        lidar.to_batch(robots, 0.0, ranges[:5])


def test_scans_come_every_other_odometry_tick():
    lidar = Lidar(world_of("testbed3"), LidarConfig())  # 5 Hz
    assert [lidar.period_ticks(rate) for rate in (10.0, 12.0, 5.0, 1.0)] == [2, 2, 1, 1]


# -- the scanner before it kept only the returns (commit bb0da22), kept as the reference -----------


def reference_ranges_bb0da22(lidar: Lidar, poses, robots=None, *, horizon=None, noise=True) -> np.ndarray:
    """`Lidar.ranges` as it was at bb0da22: a dense ``(robots, beams)`` array of first hits, then
    the noise, the blind zone and range_max on every beam (its ``_read``, verbatim)."""
    from hsi.world.lidar import NOISE_TABLE

    poses, robots, reach = lidar._check(poses, robots, horizon)
    best = np.full(len(robots) * lidar.cfg.beams, np.inf, dtype=np.float32)
    if len(robots):
        for (bearing, half), hits in (lidar._circles(poses, robots, reach), lidar._boxes_hit(poses, robots, reach)):
            for pair, k in lidar._window(bearing, half):
                flat, t = hits(pair, k)
                np.minimum.at(best, flat, t.astype(np.float32))
    cfg = lidar.cfg
    hit = np.isfinite(best)
    r = best[hit]
    if noise:
        offset = int(lidar.rng.integers(NOISE_TABLE))
        z = lidar._normals[(offset + np.flatnonzero(hit)) % NOISE_TABLE]
        std = np.where(r <= cfg.noise_knee_m, np.float32(cfg.noise_m), np.float32(cfg.noise_fraction) * r)
        r += std * z
    r[(r < cfg.range_min) | (r > cfg.range_max)] = 0.0
    best.fill(0.0)
    best[hit] = r
    return best.reshape(len(robots), cfg.beams)


@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "compiled"])
@pytest.mark.parametrize("horizon", [None, 0.6])
@pytest.mark.parametrize("name", WORLDS)
def test_the_returns_are_the_readings_of_the_code_before_them_noise_and_all(name, horizon, compiled):
    """The same seed and calls: bit for bit the dense readings of the reference, and `returns`
    names exactly the beams that read a return, in order, on either path (numpy, and compiled
    as a big swarm's scans run). Some robots see nothing (a subset of scanners far from the
    rest, and a short horizon)."""
    world = world_of(name)
    poses = scatter(world, 3)
    ours, ref = Lidar(world, world.cfg.robot.lidar, seed=5), Lidar(world, world.cfg.robot.lidar, seed=5)
    ours.compiled, ours.compiled_from = compiled, 10**9
    robots = np.array([0, 3, 4, 17, 29])
    for subset in (None, robots):
        for _ in range(2):
            expected = reference_ranges_bb0da22(ref, poses, subset, horizon=horizon)
            assert ours.ranges(poses, subset, horizon=horizon).tobytes() == expected.tobytes()
        expected = reference_ranges_bb0da22(ref, poses, subset, horizon=horizon)
        flat, r = ours.returns(poses, subset, horizon=horizon)
        assert np.array_equal(flat, np.flatnonzero(expected)) and r.tobytes() == expected.reshape(-1)[flat].tobytes()
    assert ours.returns(poses, np.zeros(0, dtype=int))[0].shape == (0,)


def test_the_returns_when_few_robots_see_anything_are_the_readings_of_the_code_before_them():
    """The field's block, 0.6 m apart, with a 0.3 m horizon: only the robots beside the one moved
    close to another see anything (the returns' scratch rows for the few scanners that have a hit)."""
    world = world_of("field")
    poses = world.poses()
    poses[0, :2] = poses[1, :2] + [0.0, 0.3]
    ours, ref = Lidar(world, world.cfg.robot.lidar, seed=9), Lidar(world, world.cfg.robot.lidar, seed=9)
    for subset in (None, np.array([1, 0, 7]), np.array([5, 6])):
        expected = reference_ranges_bb0da22(ref, poses, subset, horizon=0.3)
        flat, r = ours.returns(poses, subset, horizon=0.3)
        assert np.array_equal(flat, np.flatnonzero(expected)) and r.tobytes() == expected.reshape(-1)[flat].tobytes()
    assert 0 < len(np.unique(ours.returns(poses, horizon=0.3)[0] // 360)) < world.n / 2
