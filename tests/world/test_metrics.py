"""The swarm metrics (`hsi.world.metrics`) on synthetic poses whose values are worked out by
hand, the commands and response times on synthetic tracks with known answers, and a real
testbed3 run: the summary's field, the plot, and the recording's (``hsi replay``) equal to it."""

import asyncio
import json
import math

import numpy as np
import pytest

from hsi.world.metrics import (
    Command, SlotLayout, SwarmMetrics, Ticks, command_events, commands, formation_error, lateral_spread, polarization,
    response_time, spread,
)

pytestmark = pytest.mark.xdist_group("metrics")  # its testbed3 run, made once: one worker runs the module


def poses(*xy_theta):
    return np.array(xy_theta, dtype=float)


# -- one tick, by hand --------------------------------------------------------------------------
def test_spread_of_a_square_is_half_its_diagonal():
    # corners of a 2 x 2 square about (5, 5): every corner is sqrt(2) from the centroid
    p = poses((4, 4, 0), (6, 4, 0), (6, 6, 0), (4, 6, 0))
    assert spread(p) == pytest.approx(math.sqrt(2))
    assert lateral_spread(p) == pytest.approx(1.0)


def test_spread_of_a_line_of_three():
    # y = 0, 0.6, 1.2: distances 0.6, 0, 0.6 from the centroid -> 0.4
    p = poses((1, 0, 0), (1, 0.6, 0), (1, 1.2, 0))
    assert spread(p) == pytest.approx(0.4) and lateral_spread(p) == pytest.approx(0.4)


@pytest.mark.parametrize(("thetas", "expected"), [
    ([0.3, 0.3, 0.3], 1.0),  # aligned
    ([0, math.pi], 0.0),  # opposite
    ([0, math.pi / 2], math.sqrt(2) / 2),  # |(1, 1) / 2|
    ([0, math.pi / 2, -math.pi / 2], 1 / 3),  # testbed3's middle robot ahead, the outer two sideways
    ([0, 2 * math.pi / 3, 4 * math.pi / 3], 0.0),  # evenly round
])
def test_polarization(thetas, expected):
    p = np.array([(i, 0, th) for i, th in enumerate(thetas)], float)
    assert polarization(p) == pytest.approx(expected, abs=1e-12)


def test_polarization_of_random_headings_is_about_one_over_root_n():
    th = np.random.default_rng(0).uniform(-math.pi, math.pi, 10_000)
    assert polarization(np.stack([np.zeros_like(th), np.zeros_like(th), th], 1)) < 3 / math.sqrt(10_000)


def test_a_line_in_its_slots_anywhere_has_no_formation_error():
    f = SlotLayout.of(3, "line", spacing=0.6, row_pitch=0.6)
    slots = f.slots(np.full(3, 0.6))
    np.testing.assert_allclose(slots, [[0, -0.6], [0, 0], [0, 0.6]], atol=1e-12)
    p = poses((7, 2.0, 1), (7, 2.6, 1), (7, 3.2, 1))  # translated anywhere: no error
    assert formation_error(p, slots) == pytest.approx(0.0, abs=1e-12)


def test_formation_error_by_hand():
    f = SlotLayout.of(3, "line", spacing=0.6, row_pitch=0.6)
    # robot 1 is 0.3 m ahead: centroid x moves 0.1 ahead; offsets from the slots (-0.1, 0), (0.2, 0), (-0.1, 0)
    p = poses((0, 0, 0), (0.3, 0.6, 0), (0, 1.2, 0))
    assert formation_error(p, f.slots(np.full(3, 0.6))) == pytest.approx((0.1 + 0.2 + 0.1) / 3)
    # the robots at 0.6 m while they hold 0.3: outer robots 0.3 m off their slots, the middle on it
    p = poses((0, 0, 0), (0, 0.6, 0), (0, 1.2, 0))
    assert formation_error(p, f.slots(np.full(3, 0.3))) == pytest.approx(0.2)


def test_a_grid_slot_has_rows_along_x_front_row_ahead():
    # 4 robots, 2 columns: robots 0, 1 in the front row (ahead, +x), 2, 3 behind
    f = SlotLayout.of(4, "grid", spacing=0.5, row_pitch=0.8)
    np.testing.assert_allclose(f.slots(np.full(4, 0.5)), [[0.4, -0.25], [0.4, 0.25], [-0.4, -0.25], [-0.4, 0.25]], atol=1e-12)
    p = poses((1.8, 0.5, 0), (1.8, 1.0, 0), (1.0, 0.5, 0), (1.0, 1.0, 0))
    assert formation_error(p, f.slots(np.full(4, 0.5))) == pytest.approx(0.0, abs=1e-12)
    swapped = p[[2, 3, 0, 1]]  # the rows the wrong way round: every robot 0.8 m off
    assert formation_error(swapped, f.slots(np.full(4, 0.5))) == pytest.approx(0.8)


def test_a_short_last_row_is_on_the_lattice():
    f = SlotLayout.of(5, "grid", spacing=1.0, row_pitch=1.0)  # 3 columns, the last row of 2 shifted by 0
    assert f.ranks.tolist() == [-1, 0, 1, -1, 0] and f.rows.tolist() == [0, 0, 0, 1, 1]


# -- the accumulator ------------------------------------------------------------------------------
def line_at(x, spacing, n=3, theta=0.0):
    return np.array([(x, i * spacing, theta) for i in range(n)], float)


def test_the_accumulator_takes_each_robots_spacing_from_its_states_before_the_tick():
    f = SlotLayout.of(3, "line", spacing=0.6, row_pitch=0.6)
    m = SwarmMetrics(f, lag=2)
    m.tick(0.0, line_at(0, 0.6))
    m.state(0.05, 0, 0.3)  # robots 0 and 2 hold 0.3 from 0.05 (robot 1 in the middle says nothing: its slot is 0)
    m.state(0.05, 2, 0.3)
    m.tick(0.1, line_at(0, 0.6))  # still at 0.6: the outer two are 0.3 m off
    m.state(0.2, 0, 0.6)  # stamped at the next tick: not before it
    m.tick(0.2, line_at(0, 0.3))
    m.finish()
    # tick 0.2: robot 0 holds 0.3 still (its state at 0.2 is not before 0.2), robot 2 0.3: in formation
    assert m.series["formation_error_m"] == pytest.approx([0.0, 0.2, 0.0], abs=1e-12)


def test_a_state_that_arrives_late_still_counts_within_the_lag():
    f = SlotLayout.of(3, "line", spacing=0.6, row_pitch=0.6)
    m = SwarmMetrics(f, lag=3)
    for k in range(3):
        m.tick(k * 0.1, line_at(0, 0.3))
    m.state(0.0 - 1e-9, 0, 0.3)  # heard after three ticks, stamped before the first
    m.state(0.0 - 1e-9, 2, 0.3)
    m.finish()
    assert m.series["formation_error_m"] == pytest.approx([0, 0, 0], abs=1e-12)


def test_centroid_speed_and_every_kth_tick():
    f = SlotLayout.of(3, "line", spacing=0.6, row_pitch=0.6)
    m = SwarmMetrics(f, every=2, lag=0)
    for k in range(7):  # 0.15 m/s along x, ticks 0.1 s apart; computed at 0, 0.2, 0.4, 0.6
        m.tick(k * 0.1, line_at(0.015 * k, 0.6))
    assert m.series["t"] == pytest.approx([0, 0.2, 0.4, 0.6])
    assert m.series["centroid_speed_mps"] == pytest.approx([0, 0.15, 0.15, 0.15])


def test_the_summary_holds_median_min_max():
    f = SlotLayout.of(3, "line", spacing=0.6, row_pitch=0.6)
    m = SwarmMetrics(f, lag=0)
    for k, s in enumerate([0.6, 0.3, 0.3, 0.9]):
        m.tick(k * 0.1, line_at(0, s))
    got = m.summary([], cruise_speed=0.15)
    assert got["spread_m"] == {"median": 0.3, "min": 0.2, "max": 0.6}  # spread = 2/3 s: 0.4, 0.2, 0.2, 0.6
    assert got["polarization"] == {"median": 1.0, "min": 1.0, "max": 1.0}
    assert got["ticks"] == 4 and got["responses"] == []


# -- commands and response times --------------------------------------------------------------
def state(t, robot, mode, cause, step=0, spacing=0.6):
    return {"t": t, "robot": robot, "mode": mode, "cohesion_step": step, "cause": cause, "spacing": spacing}


def test_commands_are_the_gestures_some_robot_acted_on():
    events = [(0.0, "Peace"), (2.0, "Palm"), (3.0, "Fist"), (4.0, "C"), (5.0, "Ok"), (6.0, "C"), (7.0, "Peace")]
    states = [state(0, r, "stopped", "start") for r in range(2)] + [
        state(0.0, 0, "moving", "Peace"), state(0.0, 1, "moving", "Peace"),
        state(1.0, 0, "moving", "Peace"),  # published again for another reason: no act
        state(2.1, 0, "stopped", "Palm"), state(2.1, 1, "stopped", "Palm"),
        state(3.1, 0, "armed", "Fist"), state(3.1, 1, "armed", "Fist"),
        state(4.1, 0, "stopped", "C", 1, 0.3), state(4.1, 1, "stopped", "C", 1, 0.3),
        # (the lone C at 6.0 finds nobody armed: no state)
        state(7.1, 1, "moving", "Peace", 1, 0.3),  # robot 0 missed it
    ]
    assert commands(events, states) == [Command(0.0, "Peace", 2), Command(2.0, "Palm", 2), Command(4.0, "C", 2),
                                        Command(7.0, "Peace", 1)]


def test_decisions_stand_for_events_when_nobody_recognised():
    assert command_events([], [(1, 2.5, "Palm"), (0, 0.2, "Peace"), (1, 2.4, "Palm")]) == [(0.2, "Peace"), (2.4, "Palm")]
    assert command_events([(0.0, "Peace")], [(0, 9.0, "Peace")]) == [(0.0, "Peace")]


def test_response_time_of_a_known_ramp():
    t = np.arange(0, 10.01, 0.1)
    m = np.clip(t - 2.0, 0, 4) / 4  # from 0 at t = 2 to 1 at t = 6: 90 % at 5.6
    assert response_time(t, m, 1.0, 11.0, 0.0, 1.0) == pytest.approx(4.6)
    assert response_time(t, m, 1.0, 5.0, 0.0, 1.0) is None  # the window ends first
    assert response_time(t, m, 1.0, 11.0, 0.5, 0.5) is None  # nothing asked for
    assert response_time(t, 1 - m, 1.0, 11.0, 1.0, 0.0) == pytest.approx(4.6)  # downwards


def synthetic_run(n=3, v0=0.15, dt=0.1):
    """A line of three that starts stopped, resumes at 1 s reaching v0 0.5 s later, stops at 4 s
    (speed to zero in 0.3 s), contracts from 0.6 to 0.3 m spacing between 6 and 8.25 s (while
    commanded at 5 s), all headings +x. Its answers are known: resume 0.5 s (90 % of v0 at
    1.45 s: the first tick past it is 1.5 s), stop 0.3 s, cohesion 3.1 s (90 % of the way,
    spacing 0.6 -> 0.33, at 8.025 s: the first tick past it is 8.1 s)."""
    f = SlotLayout.of(n, "line", spacing=0.6, row_pitch=0.6)
    m = SwarmMetrics(f, lag=5)
    x, spacing = 0.0, 0.6
    states = [state(0.0, r, "stopped", "start") for r in range(n)]
    for k in range(101):
        t = round(k * dt, 10)
        if 1.0 < t <= 1.5:
            v = v0 * (t - 1.0) / 0.5
        elif 1.5 < t <= 4.0:
            v = v0
        elif 4.0 < t <= 4.3:
            v = v0 * (4.3 - t) / 0.3
        else:
            v = 0.0
        x += v * dt
        spacing = 0.6 - 0.3 * min(max(t - 6.0, 0.0) / 2.25, 1.0)
        m.tick(t, np.array([(x, i * spacing, 0.0) for i in range(n)]))
    states += [state(1.0, r, "moving", "Peace") for r in range(n)]
    states += [state(4.0, r, "stopped", "Palm") for r in range(n)]
    states += [state(5.0, r, "stopped", "C", 1, 0.3) for r in range(n)]
    for st in states:
        m.state(st["t"], st["robot"], st["spacing"])
    events = [(1.0, "Peace"), (4.0, "Palm"), (4.5, "Fist"), (5.0, "C")]
    return m, commands(events, states)


def test_response_times_of_a_synthetic_track():
    m, cmds = synthetic_run()
    got = {r["gesture"]: r for r in m.responses(cmds, cruise_speed=0.15)}
    assert got["Peace"]["response_s"] == pytest.approx(0.5) and got["Peace"]["to"] == pytest.approx(0.15)
    assert got["Palm"]["response_s"] == pytest.approx(0.3) and got["Palm"]["from"] == pytest.approx(0.15)
    assert got["C"]["from"] == pytest.approx(0.4) and got["C"]["to"] == pytest.approx(0.2)
    assert got["C"]["response_s"] == pytest.approx(3.1)


def test_a_resume_of_some_robots_asks_for_their_share_of_the_cruise_speed():
    m, cmds = synthetic_run()
    one = [Command(1.0, "Peace", 1)]  # one robot of three: the centroid can go at v0 / 3
    (r,) = m.responses(one, cruise_speed=0.15)
    assert r["to"] == pytest.approx(0.05)
    assert r["response_s"] == pytest.approx(0.2)  # 90 % of 0.05 is 0.045, passed at 1.2 s (0.06 m/s; 1.1 s: 0.03)


def test_a_stop_of_a_swarm_standing_still_has_no_response_time():
    m, _ = synthetic_run()
    (r,) = m.responses([Command(0.5, "Palm", 3)], cruise_speed=0.15)
    assert r["response_s"] is None


# -- recorded odometry as ticks -----------------------------------------------------------------
def ticks_from_odometry(samples, n):
    """Odometry samples ``(stamp, robot, x, y, theta)`` through `Ticks`, to the end."""
    ticks = Ticks(n)
    got = [done for sample in samples if (done := ticks.add(*sample)) is not None]
    return got + [done] if (done := ticks.flush()) is not None else got


def test_ticks_from_odometry_group_by_stamp_and_carry_a_missing_robot():
    samples = [(0.0, 0, 0, 0, 0), (0.1, 0, 1, 0, 0), (0.1, 1, 1, 1, 0), (0.2, 1, 2, 1, 0)]
    got = ticks_from_odometry(samples, 2)
    assert [t for t, _ in got] == [0.1, 0.2]  # 0.0: robot 1 not heard yet
    assert got[1][1].tolist() == [[1, 0, 0], [2, 1, 0]]


# -- a real run --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def testbed3_run(tmp_path_factory):
    from hsi.config import TransportConfig, load_world
    from hsi.nodes.run import RunOptions, run

    out = tmp_path_factory.mktemp("testbed3")
    summary = asyncio.run(run(RunOptions(world=load_world("testbed3"), transport=TransportConfig(kind="memory"), seed=0,
                                         out=out, video=False)))
    return summary, out


@pytest.mark.slow
def test_a_testbed3_run_has_sane_swarm_metrics(testbed3_run):
    summary, out = testbed3_run
    m = summary["swarm_metrics"]
    assert m["ticks"] == summary["ticks"]
    assert m["polarization"]["median"] > 0.95  # aligned while driving; below only during the sideways moves
    assert m["polarization"]["min"] < 0.5  # ... where the outer two turn away from the middle one
    assert 0.2 < m["spread_m"]["min"] <= m["spread_m"]["max"] < 0.5  # three robots 0.3 to 0.6 m apart
    assert m["centroid_speed_mps"]["max"] == pytest.approx(0.15, abs=0.01)  # v0
    series = json.loads((out / "summary.json").read_text())["swarm_metrics"]
    assert series == m
    responses = [r for r in m["responses"] if r["gesture"] == "C"]
    (c,) = responses
    assert c["robots"] == 3 and c["from"] == pytest.approx(0.4, abs=0.01) and c["to"] == pytest.approx(0.2)
    assert 0 < c["response_s"] < summary["sim_time_s"]
    stops = [r for r in m["responses"] if r["gesture"] == "Palm"]
    assert stops and all(0 < r["response_s"] < 1.0 for r in stops)  # a stop takes a tick or two
    assert [r["gesture"] for r in m["responses"]] == ["Peace", "Palm", "C", "Peace", "Palm", "L", "Peace"]
    assert (out / "metrics.png").stat().st_size > 10_000


@pytest.mark.slow
def test_the_formation_error_is_small_at_the_start(testbed3_run, tmp_path):
    """The jitter of the start (5 mm) and nothing more, before the first command that moves anyone
    sideways; the series is the plot's, so read it from a second accumulator fed the recording."""
    from hsi.console.recording import read_recording
    from hsi.messages import Odom

    _, out = testbed3_run
    f = SlotLayout.of(3, "line", spacing=0.6, row_pitch=0.6)
    m = SwarmMetrics(f, lag=0)
    samples = [(o.stamp, o.robot, o.x, o.y, o.theta) for o in
               (Odom.model_validate_json(r.data) for r in read_recording(out / "run.mcap") if r.topic.endswith("/odom"))]
    for t, p in ticks_from_odometry(samples, 3):
        if t < 5.0:  # before C
            m.tick(t, p)
    m.finish()
    assert max(m.series["formation_error_m"]) < 0.02


@pytest.mark.slow
def test_the_recording_gives_the_same_swarm_metrics(testbed3_run):
    from hsi.console.recording import summarise_recording

    summary, out = testbed3_run
    assert summarise_recording(out / "run.mcap")["swarm_metrics"] == summary["swarm_metrics"]


# -- turns and formation changes: the slots the robots' states say ---------------------------
def block_turned(psi, spacing=1.0, pitch=1.0, centre=(4.0, -2.0)):
    """A 3 x 3 grid in its slots (robot i in place i), turned by ``psi``, about ``centre``."""
    f = SlotLayout.of(9, "grid", spacing=spacing, row_pitch=pitch)
    u, v = -f.rows * pitch, f.ranks * spacing
    c, s = math.cos(psi), math.sin(psi)
    return f, np.stack([centre[0] + c * u - s * v, centre[1] + s * u + c * v, np.full(9, psi)], 1)


def test_a_block_turned_by_90_degrees_in_its_turned_slots_has_no_formation_error():
    f, p = block_turned(math.pi / 2)
    assert formation_error(p, f.slots(np.full(9, 1.0))) > 1.0  # the old rule: held in the world frame
    m = SwarmMetrics(f, lag=0)
    m.tick(0.0, block_turned(0.0)[1])  # at the start, in formation
    for robot in range(9):
        m.state(0.05, robot, 1.0, slot=robot, formation="grid", heading=math.pi / 2)
    m.tick(0.1, p)  # turned, every robot in its turned slot
    m.finish()
    assert m.series["formation_error_m"] == pytest.approx([0.0, 0.0], abs=1e-12)
    m = SwarmMetrics(f, lag=0)  # states that say nothing of the turn: the old rule's large error
    m.tick(0.1, p)
    assert m.series["formation_error_m"][0] > 1.0


def test_a_formation_change_takes_the_new_shapes_place_and_pitch():
    f = SlotLayout.of(3, "line", spacing=0.6, row_pitch=0.6)
    m = SwarmMetrics(f, lag=0)
    # line -> wedge, robot 0 moved to place 2, robot 2 to place 0 (the tip); wedge pitch 0.6 * sqrt(3)/2
    slots = {0: 2, 1: 1, 2: 0}
    for robot, slot in slots.items():
        m.state(0.0, robot, 0.6, slot=slot, formation="wedge", heading=0.0)
    h = 0.6 * math.sqrt(3) / 2
    wedge = {0: (0.0, 0.0), 1: (-h, -0.3), 2: (-h, 0.3)}  # place -> (x, y): the tip ahead, the arms a row behind
    p = np.array([(*wedge[slots[r]], 0.0) for r in range(3)])
    m.tick(0.1, p)
    assert m.series["formation_error_m"] == pytest.approx([0.0], abs=1e-12)


def test_the_start_state_repeated_keeps_the_start_slots_exactly():
    f = SlotLayout.of(5, "grid", spacing=1.0, row_pitch=0.9)
    p = np.random.default_rng(1).normal(size=(5, 3))
    a, b = SwarmMetrics(f, lag=0), SwarmMetrics(f, lag=0)
    for robot in range(5):
        b.state(0.0, robot, 1.0, slot=robot, formation="grid", heading=0.0)
    a.tick(0.1, p), b.tick(0.1, p)
    assert a.series == b.series
