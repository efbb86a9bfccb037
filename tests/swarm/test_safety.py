"""The safety filter (`hsi.swarm.safety`): its bounds meet the barrier's condition and are tight,
one robot and N robots compute the same, and in closed loop, with the loop's latency, two robots
driving at each other and a robot driving at a wall stop short of the safe distance."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsi.config import AgentParams, load_world, with_safety
from hsi.messages import Mode, Odom, Scan
from hsi.swarm import judge, safety
from hsi.swarm.core import MODES, SwarmCore
from hsi.swarm.rows import MANY, ONE
from tests.swarm.test_kernel import BY_HAND, drive, one_robot, sense

BEARINGS = np.deg2rad(np.arange(360.0))
MARGIN = 0.105 + 0.04


def scan_of(distance_at: dict[int, float]) -> np.ndarray:
    """A scan with the given ranges at the given beams (degrees from the heading), no return elsewhere."""
    r = np.zeros(360)
    for beam, d in distance_at.items():
        r[beam % 360] = d
    return r


def bounds(ranges, gamma=2.0, theta=0.3):
    px, py = safety.points(ranges, 1.0, 2.0, theta, BEARINGS, 0.12, 1.0, 1.0, 2.0, 2.0)
    return safety.speed_bounds(px, py, 1.0, 2.0, theta, MARGIN, gamma)


def test_an_obstacle_ahead_caps_the_speed_at_the_barrier_rate():
    v_lo, v_hi = bounds(scan_of({0: 0.5}), gamma=2.0)
    assert v_hi == pytest.approx(2.0 / 2 * (0.5 - MARGIN))  # v cos(0) <= gamma/2 * g
    assert v_lo == -math.inf
    v_lo, v_hi = bounds(scan_of({180: 0.5}), gamma=2.0)  # behind: backing up is what is capped
    assert v_hi == math.inf and v_lo == pytest.approx(-(0.5 - MARGIN))


def test_an_obstacle_beside_does_not_slow_the_robot_and_one_at_an_angle_slows_it_less():
    v_lo, v_hi = bounds(scan_of({90: 0.2, 270: 0.2}))
    assert v_lo < -1e6 and v_hi > 1e6  # (cos 90 degrees is 6e-17 in floating point, not 0)
    _, ahead = bounds(scan_of({0: 0.4}))
    _, aside = bounds(scan_of({60: 0.4}))
    assert aside == pytest.approx(ahead / math.cos(math.radians(60)), rel=1e-9)


def test_a_turn_during_the_hold_is_judged_at_its_worst_heading():
    """A point 20 degrees to the left: a robot that turns 0.4 rad left while the command is held
    faces it head on at some moment; one that turns right faces it less and less."""
    px, py = safety.points(scan_of({20: 0.5}), 1.0, 2.0, 0.3, BEARINGS, 0.12, 1.0, 1.0, 2.0, 2.0)
    g = 0.5 - MARGIN
    straight = safety.speed_bounds(px, py, 1.0, 2.0, 0.3, MARGIN, 2.0, 0.0)[1]
    left = safety.speed_bounds(px, py, 1.0, 2.0, 0.3, MARGIN, 2.0, 0.4)[1]
    right = safety.speed_bounds(px, py, 1.0, 2.0, 0.3, MARGIN, 2.0, -0.4)[1]
    assert straight == pytest.approx(g / math.cos(math.radians(20)))
    assert left == pytest.approx(g)  # cos = 1 on the way
    assert right == pytest.approx(straight)  # its start is its worst


def test_inside_the_margin_no_motion_towards_the_obstacle_but_stopping_is_always_allowed():
    v_lo, v_hi = bounds(scan_of({10: 0.13, 170: 0.13}))
    assert v_lo == 0.0 and v_hi == 0.0
    assert safety.limit(0.15, v_lo, v_hi, ONE) == 0.0


def test_returns_in_the_blind_zone_beyond_reach_or_missing_are_not_obstacles():
    assert bounds(scan_of({0: 0.1, 5: 1.2})) == (-math.inf, math.inf)  # 0.1 < range_min; 1.2 > reach
    assert bounds(np.zeros(360)) == (-math.inf, math.inf)


def test_the_rate_keeps_gamma_tau_at_most_one_over_e():
    for tau in (0.05, 0.1, 0.3, 1.0, 3.0):
        g = safety.rate(tau, 2.0, ONE)
        assert g <= 2.0 and g * tau <= 1 / math.e + 1e-12
        assert g == 2.0 or g * tau == pytest.approx(1 / math.e)


def drawn_scan(seed: int) -> np.ndarray:
    """360 ranges from a seed: no returns, the blind zone, inside the margin, near, beyond reach."""
    rng = np.random.default_rng(seed)
    kind = rng.integers(0, 5, 360)
    values = [np.zeros(360), rng.uniform(0.0, 0.12, 360), rng.uniform(0.12, MARGIN, 360), rng.uniform(MARGIN, 1.0, 360),
              rng.uniform(1.0, 3.5, 360)]
    return np.choose(kind, values)


scans = st.integers(0, 2**32 - 1).map(drawn_scan)  # (360 floats drawn by hypothesis are more data than it likes)


@settings(max_examples=60, deadline=None)
@given(scans, st.floats(-math.pi, math.pi), st.floats(0.2, 2.0))
def test_the_bounds_meet_every_constraint_and_are_tight(ranges, theta, gamma):
    r = ranges
    px, py = safety.points(r, 0.0, 0.0, theta, BEARINGS, 0.12, 1.0, 0.0, 0.0, 2.0)
    v_lo, v_hi = safety.speed_bounds(px, py, 0.0, 0.0, theta, MARGIN, gamma)
    assert v_lo <= 0.0 <= v_hi
    ok = (r >= 0.12) & (r <= 1.0)
    rho, phi = r[ok], BEARINGS[ok]  # the condition written out, beam by beam: v cos(phi) <= gamma/2 * max(rho - margin, 0)
    room = gamma / 2 * np.maximum(rho - MARGIN, 0.0)
    for v in (v_lo, v_hi):
        if math.isfinite(v):
            assert (v * np.cos(phi) <= room + 1e-9).all()
            outside = v + (1e-6 if v == v_hi else -1e-6)
            assert (outside * np.cos(phi) > room).any()  # tight: a hair beyond breaks one


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(scans, st.floats(-3, 3), st.floats(-3, 3), st.floats(-math.pi, math.pi)), min_size=1, max_size=5),
       st.floats(-math.pi, math.pi))
def test_one_robot_and_n_robots_compute_the_same_bounds_bit_for_bit(rows, heading):
    r = np.array([row[0] for row in rows], dtype=np.float32)
    x, y, th = (np.array([row[k] for row in rows]) for k in (1, 2, 3))
    n = len(rows)
    row, px, py = safety.points_of_rows(safety.Hits.of(r), x, y, th, BEARINGS, 0.12, np.full(n, 1.0), x + 0.01, y, np.full(n, 0.9))
    lo, hi = safety.speed_bounds_of_rows(row, px, py, x + 0.01, y, th + heading, MARGIN, np.full(n, 1.5), np.full(n, 0.2), n)
    for i in range(len(rows)):
        qx, qy = safety.points(r[i], float(x[i]), float(y[i]), float(th[i]), BEARINGS, 0.12, 1.0, float(x[i]) + 0.01, float(y[i]), 0.9)
        assert (qx.tobytes(), qy.tobytes()) == (px[row == i].tobytes(), py[row == i].tobytes())
        assert safety.speed_bounds(qx, qy, float(x[i]) + 0.01, float(y[i]), float(th[i]) + heading, MARGIN, 1.5, 0.2) == (lo[i], hi[i])


# -- the filter before it followed what is near (commit bb0da22), kept as the reference ----------


def reference_points_bb0da22(ranges, x, y, theta, bearings, range_min, reach, near_x, near_y, radius, xp=MANY):
    """`hsi.swarm.safety.points` as it was at bb0da22 (dense scans in, NaN-padded points out), verbatim."""
    if xp is not MANY:
        (beams,) = np.nonzero(ranges)
        rho = ranges[beams].astype(np.float64)
        ok = (rho >= range_min) & (rho <= reach) & (rho < radius + np.hypot(near_x - x, near_y - y))
        rho, angle = rho[ok], theta + bearings[beams[ok]]
        px, py = x + rho * np.cos(angle), y + rho * np.sin(angle)
        keep = np.hypot(px - near_x, py - near_y) < radius
        return px[keep], py[keep]
    rows, beams = np.nonzero(ranges)
    rho = ranges[rows, beams].astype(np.float64)
    ok = (rho >= range_min) & (rho <= reach[rows]) & (rho < (radius + np.hypot(near_x - x, near_y - y))[rows])
    rows, beams, rho = rows[ok], beams[ok], rho[ok]
    angle = theta[rows] + bearings[beams]
    px, py = x[rows] + rho * np.cos(angle), y[rows] + rho * np.sin(angle)
    keep = np.hypot(px - near_x[rows], py - near_y[rows]) < radius[rows]
    rows, px, py = rows[keep], px[keep], py[keep]
    counts = np.bincount(rows, minlength=len(ranges))
    slot = np.arange(len(rows)) - np.repeat(np.cumsum(counts) - counts, counts)
    out_x, out_y = np.full((len(ranges), int(counts.max(initial=0))), np.nan), np.full((len(ranges), int(counts.max(initial=0))), np.nan)
    out_x[rows, slot], out_y[rows, slot] = px, py
    return out_x, out_y


def reference_speed_bounds_bb0da22(px, py, x, y, theta, margin, gamma, turn=0.0, xp=MANY):
    """`hsi.swarm.safety.speed_bounds` as it was at bb0da22 (every row, NaN-padded points), verbatim."""
    dx, dy = px - xp.beam(x), py - xp.beam(y)
    rho = np.hypot(dx, dy)
    c, s = xp.beam(xp.cos(theta)), xp.beam(xp.sin(theta))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        along, across = (dx * c + dy * s) / rho, (dy * c - dx * s) / rho
        t = xp.beam(turn)
        ct, st_ = np.cos(t), np.sin(t)
        along2, across2 = along * ct + across * st_, across * ct - along * st_
        passes = (np.sign(across) != np.sign(across2)) | (across == 0.0)
        ahead = np.where(passes & (along + along2 > 0.0), 1.0, np.maximum(along, along2))
        behind = np.where(passes & (along + along2 < 0.0), -1.0, np.minimum(along, along2))
        room = (xp.beam(gamma) * 0.5) * np.maximum(rho - margin, 0.0)
        v_hi = xp.row_min(np.where(ahead > 0.0, room / ahead, np.inf))
        v_lo = xp.row_max(np.where(behind < 0.0, room / behind, -np.inf))
    return v_lo, v_hi


coords = st.floats(-20, 20, allow_nan=False)
some_rows = st.lists(st.tuples(scans, coords, coords, st.floats(-math.pi, math.pi), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5),
                               st.floats(0.05, 3.5), st.floats(0.05, 1.5), st.floats(0.05, 2.0), st.floats(-1.5, 1.5),
                               st.booleans()), min_size=1, max_size=6)


@settings(max_examples=80, deadline=None)
@given(some_rows, st.floats(0.0, 0.2))
def test_the_filter_gives_the_same_interval_as_the_code_before_it_for_the_same_scans(rows, range_min):
    """N robots' scans (some rows with no return at all: a robot with nothing near), their poses,
    where they are now, their reach, radius, rate and turn: the same points and the same
    ``[v_lo, v_hi]``, bit for bit, as the reference (dense and padded, every row judged)."""
    n = len(rows)
    r = np.array([row[0] if not row[10] else np.zeros(360) for row in rows], dtype=np.float32)
    x, y, th, ox, oy, reach, radius, gamma, turn = (np.array([row[k] for row in rows]) for k in range(1, 10))
    nx, ny = x + ox, y + oy
    ref_x, ref_y = reference_points_bb0da22(r, x, y, th, BEARINGS, range_min, reach, nx, ny, radius)
    row, px, py = safety.points_of_rows(safety.Hits.of(r), x, y, th, BEARINGS, range_min, reach, nx, ny, radius)
    for i in range(n):
        kept = ref_x[i] == ref_x[i]
        assert (px[row == i].tobytes(), py[row == i].tobytes()) == (ref_x[i][kept].tobytes(), ref_y[i][kept].tobytes())
    ref = reference_speed_bounds_bb0da22(ref_x, ref_y, nx, ny, th, MARGIN, gamma, turn)
    new = safety.speed_bounds_of_rows(row, px, py, nx, ny, th, MARGIN, gamma, turn, n)
    assert (new[0].tobytes(), new[1].tobytes()) == (ref[0].tobytes(), ref[1].tobytes())
    hits = safety.Hits.of(r)  # compiled, as a crowd's: the same points (also of some rows only), the same interval
    for dirty in (np.ones(n, dtype=bool), np.arange(n) % 2 == 0):
        got = judge.keep_points(hits.row, hits.beam, hits.rho, dirty, x, y, th, BEARINGS, range_min, reach,
                                radius + np.hypot(nx - x, ny - y), nx, ny, radius)
        want = safety.points_of_rows(hits.rows(dirty), x, y, th, BEARINGS, range_min, reach, nx, ny, radius)
        assert [a.tobytes() for a in got[:3]] == [a.tobytes() for a in want]
        d = np.hypot(want[1] - nx[want[0]], want[2] - ny[want[0]])
        near = np.full(n, np.inf)
        np.minimum.at(near, want[0], d)
        assert got[3].tobytes() == d.tobytes() and got[4].tobytes() == near.tobytes()
    fast = judge.bounds(row, px, py, nx, ny, th, MARGIN, gamma, turn, n)
    assert (fast[0].tobytes(), fast[1].tobytes()) == (ref[0].tobytes(), ref[1].tobytes())
    for i in range(n):  # and one robot's, as its own process computes it
        qx, qy = safety.points(r[i], float(x[i]), float(y[i]), float(th[i]), BEARINGS, range_min, float(reach[i]), float(nx[i]),
                               float(ny[i]), float(radius[i]))
        one = safety.speed_bounds(qx, qy, float(nx[i]), float(ny[i]), float(th[i]), MARGIN, float(gamma[i]), float(turn[i]))
        assert one == reference_speed_bounds_bb0da22(qx, qy, float(nx[i]), float(ny[i]), float(th[i]), MARGIN, float(gamma[i]),
                                                     float(turn[i]), ONE) == (new[0][i], new[1][i])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 7), coords, coords), min_size=0, max_size=40), st.lists(st.tuples(coords, coords,
       st.floats(-math.pi, math.pi), st.floats(0.05, 2.0), st.floats(-1.5, 1.5)), min_size=8, max_size=8))
def test_the_bounds_of_points_given_row_by_row_are_those_of_the_padded_rows(points, poses):
    """Points in any order, each with its row (rows with none among them), against the
    reference on the same points NaN-padded."""
    n = 8
    x, y, th, gamma, turn = (np.array([p[k] for p in poses]) for k in range(5))
    row = np.array([p[0] for p in points], dtype=np.intp)
    px, py = np.array([p[1] for p in points], dtype=float), np.array([p[2] for p in points], dtype=float)
    width = int(np.bincount(row, minlength=n).max(initial=0))
    pad_x, pad_y = np.full((n, width), np.nan), np.full((n, width), np.nan)
    for i in range(n):
        k = np.flatnonzero(row == i)
        pad_x[i, : len(k)], pad_y[i, : len(k)] = px[k], py[k]
    ref = reference_speed_bounds_bb0da22(pad_x, pad_y, x, y, th, MARGIN, gamma, turn)
    new = safety.speed_bounds_of_rows(row, px, py, x, y, th, MARGIN, gamma, turn, n)
    assert (new[0].tobytes(), new[1].tobytes()) == (ref[0].tobytes(), ref[1].tobytes())
    fast = judge.bounds(row, px, py, x, y, th, MARGIN, gamma, turn, n)  # compiled, as a crowd's
    assert (fast[0].tobytes(), fast[1].tobytes()) == (ref[0].tobytes(), ref[1].tobytes())


def test_the_compiled_bounds_of_a_point_at_the_robots_centre_are_numpys():
    """A point at the robot's centre (rho = 0: every cosine NaN) and one exactly ahead or beside,
    with a turn of 0: numpy's NaN rules, bit for bit."""
    x, y, th = np.array([0.0, 1.0]), np.array([0.0, 0.0]), np.array([0.0, math.pi / 2])
    row = np.array([0, 0, 1, 1, 1], dtype=np.intp)
    px, py = np.array([0.0, 0.3, 1.0, 1.0, 1.2]), np.array([0.0, 0.0, 0.0, 0.4, 0.0])
    for turn in (np.zeros(2), np.array([0.3, -0.2])):
        want = safety.speed_bounds_of_rows(row, px, py, x, y, th, MARGIN, np.array([2.0, 1.0]), turn, 2)
        got = judge.bounds(row, px, py, x, y, th, MARGIN, np.array([2.0, 1.0]), turn, 2)
        assert (got[0].tobytes(), got[1].tobytes()) == (want[0].tobytes(), want[1].tobytes())


def _closed_loop(gap0: float, lag_steps: int, dt: float = 0.01, seconds: float = 20.0, speed: float = 0.22) -> float:
    """Two robots on a line driving at each other at full speed, each filtered from the gap it
    saw ``lag_steps`` steps ago, at the rate the filter picks for that lag: the smallest gap."""
    tau = lag_steps * dt + dt
    gamma = safety.rate(tau, 2.0, ONE)
    history = [gap0] * (lag_steps + 1)
    gap, smallest = gap0, gap0
    for _ in range(int(seconds / dt)):
        seen = history[-1 - lag_steps]
        rho = seen + MARGIN  # the range to the nearest point of the other robot
        v = min(speed, gamma / 2 * max(rho - MARGIN, 0.0))  # both the same, by symmetry
        gap -= 2 * v * dt
        history.append(gap)
        smallest = min(smallest, gap)
    return smallest


@pytest.mark.parametrize("lag_s", [0.0, 0.2, 0.5, 1.2])
def test_two_robots_driving_at_each_other_keep_their_distance_whatever_the_latency(lag_s):
    """The delayed barrier: with gamma = 1 / (e tau), the gap never reaches zero (it would with
    gamma at its maximum and a 1.2 s loop: checked too, so the rule is what keeps it)."""
    assert _closed_loop(0.8, round(lag_s / 0.01)) > 0.0


def test_without_the_latency_rule_a_slow_loop_would_overshoot():
    dt, lag = 0.01, 120
    history, gap, smallest = [0.5] * (lag + 1), 0.5, 0.5
    for _ in range(3000):
        v = min(0.22, 2.0 / 2 * max(history[-1 - lag], 0.0))
        gap -= 2 * v * dt
        history.append(gap)
        smallest = min(smallest, gap)
    assert smallest < 0.0


# -- in the agent -------------------------------------------------------------------------


@pytest.fixture
def agent() -> SwarmCore:
    """The middle robot's core (y = 1.25), moving; moved by hand (`BY_HAND`)."""
    a = one_robot(AgentParams.from_world(load_world("testbed3"), 1), BY_HAND)
    a.on_gesture("Peace", 0.0)
    return a


def scan(robot: int, stamp: float, ranges: np.ndarray) -> Scan:
    return Scan(robot=robot, stamp=stamp, ranges=np.asarray(ranges, dtype="<f4").tobytes())


def test_with_no_scan_the_robot_does_not_move_and_goes_stale_after_the_grace(agent):
    assert drive(agent, Odom(robot=1, stamp=0.0, x=0.5, y=1.25, theta=0.0), 0.0) == (0.0, 0.0)
    assert agent.on_tick(0.5) == (False, False) and MODES[agent.modes] is Mode.MOVING
    assert drive(agent, Odom(robot=1, stamp=1.0, x=0.5, y=1.25, theta=0.0), 1.0) == (0.0, 0.0)
    assert agent.on_tick(1.01) == (True, True)  # stale: to be sent a stop now
    assert MODES[agent.modes] is Mode.STALE and agent.cause == "scan stale"
    assert sense(agent, scan(1, 1.0, np.zeros(360)))
    assert agent.on_tick(1.05) == (True, False) and MODES[agent.modes] is Mode.MOVING and agent.cause == "scan back"
    v, _ = drive(agent, Odom(robot=1, stamp=1.1, x=0.5, y=1.25, theta=0.0), 1.1)
    assert v > 0


def test_a_scan_of_another_scanner_is_refused(agent):
    assert not sense(agent, scan(1, 0.0, np.zeros(180)))  # 180 beams: not this robot's LDS-01
    assert agent.safety.scan_stamp != agent.safety.scan_stamp  # (nan: none taken)


def test_a_wall_ahead_slows_and_stops_the_robot_and_each_intervention_is_counted(agent):
    sense(agent, scan(1, 0.0, scan_of({0: 0.25})))
    v, _ = drive(agent, Odom(robot=1, stamp=0.0, x=0.5, y=1.25, theta=0.0), 0.0)
    assert 0 < v < 0.15  # the controller asked for v0 = 0.15
    state = agent.state(0, 0.0)
    assert state.interventions == 1 and state.intervention_dv == pytest.approx(0.15 - v)
    sense(agent, scan(1, 0.1, scan_of({0: 0.14})))  # inside the margin
    assert drive(agent, Odom(robot=1, stamp=0.1, x=0.5, y=1.25, theta=0.0), 0.1)[0] == 0.0
    assert agent.state(0, 0.1).interventions == 2


def test_the_scan_is_seen_from_where_it_was_taken(agent):
    """A scan is taken at the pose whose odometry is nearest its stamp: a wall 0.5 m ahead of
    that pose is 0.3 m ahead after the robot drove 0.2 m (and beside it after a quarter turn)."""
    drive(agent, Odom(robot=1, stamp=0.0, x=0.5, y=1.25, theta=0.0), 0.0)
    sense(agent, scan(1, 0.0, scan_of({0: 0.5})))
    v, _ = drive(agent, Odom(robot=1, stamp=0.1, x=0.7, y=1.25, theta=0.0), 0.1)
    tau = 0.1 + 0.0 + 0.1  # the scan's age, twice the odometry's, the period
    assert v == pytest.approx(min(0.15, safety.rate(tau, 2.0, ONE) / 2 * (0.3 - MARGIN)))
    before = agent.state(0, 0.1).interventions  # (the first command, with no scan yet, was one: a stop)
    drive(agent, Odom(robot=1, stamp=0.2, x=0.7, y=1.25, theta=math.pi / 2), 0.2)
    assert agent.state(0, 0.2).interventions == before == 2  # the wall is beside it now: no limit


def test_safety_off_is_the_controller_alone():
    a = one_robot(AgentParams.from_world(with_safety(load_world("testbed3"), False), 1))
    a.on_gesture("Peace", 0.0)
    assert drive(a, Odom(robot=1, stamp=0.0, x=0.5, y=1.25, theta=0.0), 0.0)[0] == pytest.approx(0.15)


@settings(max_examples=150, deadline=None)
@given(scans, coords, coords, st.floats(-math.pi, math.pi), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(0.05, 2.0),
       st.floats(-1.0, 1.0), st.floats(-0.3, 0.3))
def test_a_speed_surely_allowed_is_inside_the_interval(ranges, x, y, theta, ox, oy, gamma, turn, v):
    """`surely_allows` never says yes to a speed outside ``[v_lo, v_hi]`` (the reference's, on the
    same points): the filter may skip judging such a command and leave it as it is."""
    px, py = safety.points(ranges.astype(np.float32), x, y, theta, BEARINGS, 0.12, 1.0, x + ox, y + oy, 1.2)
    if safety.surely_allows(px, py, x + ox, y + oy, theta, MARGIN, gamma, turn, v):
        v_lo, v_hi = reference_speed_bounds_bb0da22(px, py, x + ox, y + oy, theta, MARGIN, gamma, turn, ONE)
        assert v_lo <= v <= v_hi


def test_a_speed_surely_allowed_is_said_so_beside_a_neighbour_and_not_towards_it():
    """A point 0.25 m to the left: driving on is surely allowed; a point as near ahead is not."""
    side = safety.points(scan_of({90: 0.25}), 1.0, 2.0, 0.0, BEARINGS, 0.12, 1.0, 1.0, 2.0, 1.0)
    ahead = safety.points(scan_of({0: 0.25}), 1.0, 2.0, 0.0, BEARINGS, 0.12, 1.0, 1.0, 2.0, 1.0)
    assert safety.surely_allows(*side, 1.0, 2.0, 0.0, MARGIN, 1.8, 0.01, 0.15)
    assert not safety.surely_allows(*ahead, 1.0, 2.0, 0.0, MARGIN, 1.8, 0.01, 0.15)
    assert safety.speed_bounds(*ahead, 1.0, 2.0, 0.0, MARGIN, 1.8, 0.01)[1] < 0.15  # (and it does limit it)


@pytest.mark.parametrize("numba", [True, False], ids=["numba installed", "without numba"])
def test_a_crowds_points_turn_compiled_once_numpy_has_cost_the_load_if_numba_is_there(monkeypatch, numba):
    """Batches of `COMPILED_POINTS` points or more count: once numpy has spent `COMPILE_AFTER_S`
    on them, the crowd is judged compiled; smaller batches never count. Without numba (a robot's
    Raspberry Pi: the ``sim`` extra not installed) it stays on numpy, whatever the cost."""
    monkeypatch.setattr(safety, "can_compile", lambda: numba)
    cfg = with_safety(load_world("field", robots=4), True)
    rows = safety.SafetyRows(cfg.robot, safety.Limits.from_world(cfg), 4)
    rows._count(safety.COMPILED_POINTS - 1, 10 * safety.COMPILE_AFTER_S)  # (a small batch, however slow: not counted)
    assert not rows.compiled and rows.numpy_s == 0
    rows._count(safety.COMPILED_POINTS, 0.6 * safety.COMPILE_AFTER_S)
    assert not rows.compiled
    rows._count(safety.COMPILED_POINTS, 0.6 * safety.COMPILE_AFTER_S)
    assert rows.compiled is numba
