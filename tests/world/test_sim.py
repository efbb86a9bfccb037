import math

import numpy as np
import pytest

from hsi.config import load_world
from hsi.world.sim import World


@pytest.fixture
def tb3():
    return load_world("testbed3")


def test_reset_places_robots_on_the_start_line(tb3):
    world = World(tb3.model_copy(update={"swarm": tb3.swarm.model_copy(update={"jitter": 0.0})}))
    poses = world.reset(seed=1)
    assert poses[:, 0] == pytest.approx([0.5, 0.5, 0.5])
    assert poses[:, 1] == pytest.approx([0.65, 1.25, 1.85])  # 0.6 m apart, centred
    assert poses[:, 2] == pytest.approx([0.0, 0.0, 0.0])


def test_start_noise_is_seeded(tb3):
    a, b, c = (World(tb3).reset(seed=s) for s in (3, 3, 4))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_walls_have_their_openings(tb3):
    boxes = tb3.wall_boxes()
    # testbed3: one wall at x = 1.5 m with an opening from y = 0.75 to 1.75 m
    assert np.allclose(boxes, [(1.475, 0.0, 1.525, 0.75), (1.475, 1.75, 1.525, 2.5)])


def test_a_robot_driven_into_a_wall_stops_there_and_counts_one_collision(tb3):
    world = World(tb3.model_copy(update={"swarm": tb3.swarm.model_copy(update={"jitter": 0.0})}))
    world.reset(seed=0)
    cmd = np.array([[0.2, 0.0], [0.0, 0.0], [0.0, 0.0]])  # only robot 0 (y = 0.65, behind the wall)
    for _ in range(1000):  # 10 s at 0.2 m/s: it would travel 2 m without the wall
        world.step(cmd)
    x = world.poses()[0, 0]
    face = 1.5 - 0.025 - tb3.robot.radius  # the wall's near face, minus the body radius
    assert face - 0.005 < x < face + 0.003  # stopped at the wall, at most 3 mm inside it
    assert world.metrics.robot_wall == 1
    assert world.measure_clearance() < 0.003


def test_two_robots_meeting_count_a_robot_robot_collision(tb3):
    world = World(tb3.model_copy(update={"swarm": tb3.swarm.model_copy(update={"jitter": 0.0})}))
    world.reset(seed=0)
    # robots 0 and 1 turn towards each other (+y and -y) and drive
    for _ in range(60):
        world.step(np.array([[0.0, math.pi / 2 / 0.6], [0.0, -math.pi / 2 / 0.6], [0.0, 0.0]]))
    for _ in range(300):
        world.step(np.array([[0.2, 0.0], [0.2, 0.0], [0.0, 0.0]]))
    assert world.metrics.robot_robot == 1
    assert world.metrics.robot_wall == 0


def test_commands_beyond_the_limits_are_clipped_and_counted(tb3):
    world = World(tb3)
    world.reset(seed=0)
    start = world.poses()[1, 0]
    for _ in range(100):  # 1 s
        world.step(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 9.0]]))
    # 1 s at the clipped limits, to within one step of 0.01 s
    assert 0.22 * 0.99 - 1e-6 <= world.poses()[1, 0] - start <= 0.22 + 1e-6  # max_v
    assert 2.84 * 0.99 - 1e-6 <= world.poses()[2, 2] <= 2.84 + 1e-6  # max_omega
    assert world.metrics.actuator == 200  # two robots over their limits for 100 steps


def test_clearance_of_a_known_placement(tb3):
    world = World(tb3.model_copy(update={"swarm": tb3.swarm.model_copy(update={"jitter": 0.0})}))
    world.reset(seed=0)
    # at the start: neighbours 0.6 m apart (gap 0.39), the wall 0.975 m ahead, the lower
    # edge 0.65 m away: the nearest thing is the other robot
    assert world.measure_clearance() == pytest.approx(0.6 - 2 * 0.105)
    poses = np.array([[1.2, 0.65, 0.0], [0.5, 1.25, 0.0], [0.5, 1.85, 0.0]])
    assert world.measure_clearance(poses) == pytest.approx(1.475 - 1.2 - 0.105)


def test_step_before_reset_and_wrong_shapes_are_clear_errors(tb3):
    world = World(tb3)
    with pytest.raises(RuntimeError, match="reset"):
        world.step(np.zeros((3, 2)))
    world.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(3, 2\)"):
        world.step(np.zeros((2, 2)))


def test_nearest_pair_matches_brute_force():
    from hsi.world.sim import _nearest_pair

    rng = np.random.default_rng(0)
    for n, spread in ((2, 1.0), (50, 1.0), (400, 30.0), (300, 0.5)):
        xy = rng.uniform(0, spread, (n, 2))
        xy[: n // 4, 0] = 0.0  # many points on one line, as in a formation
        d = np.sqrt(((xy[:, None] - xy[None]) ** 2).sum(-1))
        d[np.diag_indices(n)] = np.inf
        assert _nearest_pair(xy) == pytest.approx(d.min())


@pytest.mark.parametrize("n, spread", [(2, 1.0), (3, 0.01), (500, 10.0), (2000, 60.0)])
def test_the_grid_nearest_pair_is_the_sweeps_bit_for_bit(n, spread):
    from hsi.world.sim import _nearest_pair, _nearest_pair_sweep

    rng = np.random.default_rng(n)
    lattice = np.stack(np.meshgrid(np.arange(50) * 0.6, np.arange(40) * 0.6), -1).reshape(-1, 2)[:n]
    for xy in (rng.uniform(0, spread, (n, 2)), lattice + rng.normal(0, 0.01, lattice.shape), np.round(rng.uniform(0, spread, (n, 2)), 1)):
        assert _nearest_pair(xy) == _nearest_pair_sweep(xy)  # exact, not approximately


@pytest.mark.parametrize("seed", range(4))
def test_the_worlds_pair_list_gives_the_nearest_pair_bit_for_bit(seed):
    """A swarm that drifts, crowds and scatters, looked at again and again: the world's list of
    candidate pairs gives `_nearest_pair`'s value every time (built again when it must be)."""
    from hsi.world.sim import _nearest_pair, _PairList

    rng = np.random.default_rng(seed)
    xy = np.stack(np.meshgrid(np.arange(30) * 0.6, np.arange(20) * 0.6), -1).reshape(-1, 2)
    pairs, built = _PairList(), 0
    for tick in range(300):
        step = rng.normal(0, 0.004, xy.shape) + [0.015, 0.0]  # the formation moves on together, each robot a little apart
        if tick % 50 == 0:
            step[rng.integers(len(xy))] += rng.normal(0, 0.3, 2)  # now and then one robot jumps
        if 100 <= tick < 150:
            step -= 0.004 * (xy - xy.mean(axis=0))  # the swarm closes up
        xy = xy + step
        at = pairs.at
        assert pairs.nearest(xy) == _nearest_pair(xy)
        built += pairs.at is not at
    assert 1 < built < 150  # it was kept for most looks, and built again when it had to be


@pytest.mark.parametrize("name, robots", [("testbed3", None), ("field", 30), ("gate", None)])
def test_the_angles_the_world_knows_without_reading_are_pymunks(name, robots):
    """Robots driven at random turns, into walls and each other (contacts begin and end): after
    every step where the world says it knows the angles, they are pymunk's own, bit for bit; and
    it did know them most of the time."""
    world = World(load_world(name, robots=robots) if robots else load_world(name))
    world.reset(seed=1)
    rng = np.random.default_rng(2)
    known = 0
    for step in range(1500):
        if step % 50 == 0:
            commands = np.column_stack([rng.uniform(0.0, 0.22, world.n), rng.uniform(-2.8, 2.8, world.n)])
        world.step(commands)
        if world._angle is not None:
            known += 1
            assert world._angle.tobytes() == world.poses()[:, 2].tobytes(), f"step {step}"
    assert world.metrics.collisions > 0 and known > 200


def test_numpy_cos_and_sin_are_the_bodies_rotation_vectors():
    """The world sets a free robot's velocity from numpy's cos/sin of its angle: they must be,
    bit for bit, what chipmunk's own rotation vector holds, or a run would differ by machine."""
    import pymunk

    angles = np.random.default_rng(0).uniform(-50.0, 50.0, 2000)
    cos, sin = np.cos(angles), np.sin(angles)  # on an array, as the world computes them
    body = pymunk.Body(1.0, 1.0)
    for a, c, s in zip(angles.tolist(), cos.tolist(), sin.tolist()):
        body.angle = a
        assert body.rotation_vector == (c, s)
