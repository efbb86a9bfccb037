"""The behaviours of a grammar's rules (`hsi.swarm.behaviours`), each robot computing alone: the
geometry of turns, formations and the return from the formulas in its docstring, speeds within
the limits, hold; and N robots in one core (the kernel's rows) deciding as N agents of one robot
each, with these rules too."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsi import lattice
from hsi.config import AgentParams, load_grammar, load_world, with_grammar, with_safety
from hsi.messages import Mode
from hsi.swarm.behaviours import MIN_SPEED, to_frame, to_world
from hsi.swarm.core import MODES, SwarmCore
from tests.swarm.test_kernel import Pair, neighbours, play, step

EXTENDED = load_grammar("extended")


def core_of(world: str, robots: int | None = None, grammar=EXTENDED, safety: bool = True):
    cfg = with_safety(with_grammar(load_world(world, robots=robots), grammar), safety)
    return cfg, SwarmCore([AgentParams.from_world(cfg, i) for i in range(cfg.swarm.count)])


def at(k: SwarmCore, x, y, stamp: float = 0.0, theta=None) -> None:
    """Odometry: every robot at ``(x, y)`` (a jump allowed: ``stamp`` far enough after the last)."""
    n = k.n
    k.on_odom(np.ones(n, dtype=bool), np.asarray(x, float), np.asarray(y, float), np.zeros(n) if theta is None else theta, stamp, stamp)


def show(k: SwarmCore, gestures: str, now: float = 1.0) -> None:
    for g in gestures.split():
        k.on_gesture(g, now)


def first(k):  # waypoint 0 of each robot: its place in the plan
    return np.stack([k.path_x, k.path_y], axis=1)


def last(k):  # the last waypoint: its goal
    return np.stack([k.path_x + k.m * k.path_dx, k.path_y + k.m * k.path_dy], axis=1)


def rotate(v, angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], axis=1)


def starts(cfg):
    return np.array([[cfg.start_x(i), cfg.start_y(i)] for i in range(cfg.swarm.count)])


def test_the_frame_of_the_papers_direction_is_the_world_exactly():
    x, y = np.array([0.5, 1.1, -3.0, 7.25]), np.array([0.65, 1.85, 2.0, -0.1])
    assert [a.tolist() for a in to_frame(x, y, 1.0, 0.0)] == [x.tolist(), y.tolist()]
    assert [a.tolist() for a in to_world(x, y, 1.0, 0.0)] == [x.tolist(), y.tolist()]
    c, s = math.cos(0.7), math.sin(0.7)
    assert np.allclose(to_world(*to_frame(x, y, c, s), c, s), (x, y), atol=1e-12)


# -- turn ------------------------------------------------------------------------------------
@pytest.mark.parametrize("gestures, angle", [("Ok L", math.pi / 2), ("Ok C", -math.pi / 2)])
def test_a_line_of_three_turns_about_its_centre(gestures, angle):
    """testbed3: three robots 0.6 m apart at x = 0.5 about y = 1.25. Turned by 90 degrees, the
    line stands across the new direction about the same centre: robot of rank r at
    (0.5 - r sin a * 0.6, 1.25 + r cos a * 0.6), i.e. x = 0.5 -/+ 0.6 r; the leg keeps its 1.5 m."""
    cfg, k = core_of("testbed3")
    at(k, k.start_x, k.start_y)
    show(k, gestures)
    ranks = np.array([-1.0, 0.0, 1.0])
    want = np.stack([0.5 - np.sin(angle) * 0.6 * ranks, 1.25 + np.cos(angle) * 0.6 * ranks], axis=1)
    assert np.allclose(first(k), want, atol=1e-12)
    assert np.allclose(last(k) - first(k), [[0.0, 1.5 * np.sign(angle)]] * 3, atol=1e-12)  # ahead, 2.0 - 0.5 m
    assert np.allclose(k.psi, angle) and all(k.state(i, 1.0).heading == pytest.approx(angle) for i in range(3))
    assert k.state(0, 1.0).cause == gestures.split()[-1] and k.due(1.0).all()


def same_set(a, b, tol=1e-9) -> bool:
    """Two sets of points, whatever their order."""
    return np.allclose(a[np.lexsort(np.round(a.T[::-1], 6))], b[np.lexsort(np.round(b.T[::-1], 6))], atol=tol)


@pytest.mark.parametrize("robots, angle_deg", [(9, 90.0), (9, 30.0), (16, -135.0), (7, 180.0), (12, 90.0)])
def test_a_block_turns_as_a_rigid_body_about_its_planned_centre(tmp_path, robots, angle_deg):
    """The field's grid: the formation's places turn about its centre, (start_x + depth / 2,
    centre_y), C + R(a) (p - C); each robot takes one of them (`behaviours.assign`), and a full
    block turned by a right angle keeps every robot where it stands: the lattice turned is the
    lattice."""
    path = tmp_path / "turn.toml"
    path.write_text(f'stop = "Palm"\nresume = "Peace"\narm_timeout_s = 5.0\n[[rule]]\nsequence = ["Ok"]\nbehaviour = "turn"\n'
                    f'angle_deg = {angle_deg}\n')
    cfg, k = core_of("field", robots, load_grammar(path))
    p = starts(cfg)
    at(k, p[:, 0], p[:, 1])
    centre = np.array([cfg.swarm.start_x + cfg.swarm.depth / 2, cfg.centre_y])
    show(k, "Ok")
    a = math.radians(angle_deg)
    assert same_set(first(k), centre + rotate(p - centre, a))
    assert sorted(k.slot.tolist()) == list(range(robots))  # one robot in each place
    if robots in (9, 16) and angle_deg % 90 == 0:
        assert np.allclose(first(k), p, atol=1e-9)  # nobody moves: the block turns on the spot
    heading = np.array([math.cos(a), math.sin(a)])
    travel = last(k) - first(k)
    assert np.allclose(travel, np.outer(np.full(robots, cfg.swarm.goal_x - cfg.swarm.start_x), heading), atol=1e-9)
    assert np.allclose(k.psi, a) and (k.rank.tolist(), k.ahead.tolist()) == (
        [lattice.place(j, robots, "grid").rank for j in k.slot.tolist()],
        [lattice.place(j, robots, "grid").rows_ahead_of_back * cfg.swarm.row_pitch for j in k.slot.tolist()])


@pytest.mark.parametrize("angle_deg", [180.0, 135.0])
def test_a_line_turned_further_than_a_right_angle_swings_the_shorter_way(tmp_path, angle_deg):
    """A line is the same line turned by 180 degrees: so turned by 180 every robot keeps its
    place, and turned by 135 the robots take the places of the line turned by -45 (each
    rank r at C + R(135) (0, -r s)): none crosses the centre."""
    path = tmp_path / "turn.toml"
    path.write_text(f'stop = "Palm"\nresume = "Peace"\narm_timeout_s = 5.0\n[[rule]]\nsequence = ["Ok"]\nbehaviour = "turn"\n'
                    f'angle_deg = {angle_deg}\n')
    cfg, k = core_of("testbed3", grammar=load_grammar(path))
    p = np.stack([k.start_x, k.start_y], axis=1)
    at(k, p[:, 0], p[:, 1])
    show(k, "Ok")
    centre, a = np.array([0.5, 1.25]), math.radians(angle_deg)
    assert np.allclose(first(k), centre + rotate((centre - p) * [1, 1], a), atol=1e-9)  # (r -> -r)
    assert np.allclose(k.psi, a)


def test_turning_back_from_the_new_places_gives_the_old_ones():
    cfg, k = core_of("field", 9)
    p = starts(cfg)
    at(k, p[:, 0], p[:, 1])
    show(k, "Ok L")
    at(k, k.path_x, k.path_y, stamp=100.0)  # the robots took their new places
    show(k, "Ok C", 101.0)
    assert np.allclose(first(k), p, atol=1e-9) and np.allclose(k.psi, 0.0, atol=0) and np.allclose(k.cos, 1.0)
    assert np.allclose(last(k)[:, 0], [cfg.swarm.goal_x + a for a in k.ahead], atol=1e-9)  # the goal line again


def test_the_planned_centre_is_the_plans_not_where_the_robots_are():
    """Every robot knows the planned centre from the commands and their times alone: it starts
    on the start line and moves on at the robots' speed while the swarm moves (Peace at 0,
    Palm at 4 s: 0.6 m at 0.15 m/s). A robot behind its place (robot 0, 0.1 m) takes the same
    new place as one in it would."""
    cfg, k = core_of("testbed3")
    at(k, k.start_x + 0.6 - np.array([0.1, 0.0, 0.0]), k.start_y, stamp=10.0)
    show(k, "Peace", 0.0)
    show(k, "Palm", 4.0)
    show(k, "Ok L", 5.0)
    centre = np.array([0.5 + 0.6, 1.25])
    assert np.allclose(first(k), centre + np.array([[0.6, 0.0], [0.0, 0.0], [-0.6, 0.0]]), atol=1e-12)
    assert np.allclose(k.lead_u, 1.25)  # (the centre, now along +y)


# -- speed -----------------------------------------------------------------------------------
def test_speed_changes_within_the_robots_limits_and_the_commands_follow():
    cfg, k = core_of("testbed3", safety=False)
    at(k, k.start_x, k.start_y)
    show(k, "Peace", 0.0)
    v0, top = cfg.robot.v0, cfg.robot.max_v
    assert k.speed is None and k.state(0, 0.0).speed == v0
    show(k, "L L")
    assert k.speed.tolist() == [min(v0 * 1.5, top)] * 3 == [top] * 3  # 0.225 m/s is beyond the Burger's 0.22
    show(k, "C C")
    assert k.speed.tolist() == pytest.approx([top * 0.75] * 3)
    _, v, _ = k.on_odom(np.ones(3, dtype=bool), k.start_x + 0.01, k.start_y, np.zeros(3), 0.1, 0.1)
    assert v.tolist() == pytest.approx([top * 0.75] * 3)  # on its lane, straight ahead: v = speed * cos 0
    for _ in range(12):
        show(k, "C C")
    assert k.speed.tolist() == [MIN_SPEED] * 3 and k.state(2, 1.0).speed == MIN_SPEED
    assert MODES[int(k.modes[0])] is Mode.MOVING  # (speed rules are given on the move)


# -- formation -------------------------------------------------------------------------------
def places(shape, n, spacing, pitch):
    """(a - D/2, r s) of every robot: its place about the formation's centre, from `hsi.lattice`."""
    depth = lattice.depth_rows(n, shape) * pitch
    return np.array([[lattice.place(i, n, shape).rows_ahead_of_back * pitch - depth / 2, lattice.place(i, n, shape).rank * spacing]
                     for i in range(n)])


@pytest.mark.parametrize("gestures, shape", [("Ok Fist C", "hex"), ("Ok Fist Ok", "wedge"), ("Ok Fist Fist", "grid")])
def test_a_new_formation_is_centred_where_the_old_one_was_at_the_same_spacing(gestures, shape):
    """From the field's 3 x 3 grid: the places of the new shape about the same centre, at the same
    spacing (rows sqrt(3)/2 s apart for hex and wedge), one robot in each; rows taken front first."""
    cfg, k = core_of("field", 9)
    p = starts(cfg)
    at(k, p[:, 0], p[:, 1])
    centre = np.array([cfg.swarm.start_x + cfg.swarm.depth / 2, cfg.centre_y])
    show(k, gestures)
    s = cfg.swarm.spacing
    want = centre + places(shape, 9, s, lattice.pitch(shape, s))
    assert sorted(k.slot.tolist()) == list(range(9)) and np.allclose(first(k), want[k.slot], atol=1e-9)
    assert k.spacing.tolist() == [s] * 9 and all(k.state(i, 1.0).formation == shape for i in range(9))
    distance = np.linalg.norm(want[:, None] - want[None], axis=-1)
    assert distance[~np.eye(9, dtype=bool)].min() == pytest.approx(s)  # neighbours one spacing apart, none nearer
    if shape == "wedge":  # place 0 at the tip, the arms 1, 3, 5, 7 and 2, 4, 6, 8, each place s from the next
        for arm in ([0, 1, 3, 5, 7], [0, 2, 4, 6, 8]):
            assert np.allclose(np.linalg.norm(np.diff(want[arm], axis=0), axis=1), s)
        assert want[0, 0] == pytest.approx(want[:, 0].max())  # the tip ahead
        assert k.ahead[k.slot.tolist().index(0)] == pytest.approx(4 * s * math.sqrt(3) / 2)
    if shape == "grid":  # the same shape: every robot stays
        assert np.allclose(first(k), p, atol=1e-9)
    assert np.allclose(last(k)[:, 0], cfg.swarm.goal_x + k.ahead, atol=1e-9)  # the back row still ends on the goal line


def test_a_line_too_wide_for_the_arena_is_narrowed_to_fit():
    """The field is as wide as its block (3 x 3, 0.6 m): its robots' spacing bound keeps the
    outermost 1.445 m from the centre line, so a line of 9 (reach 4) is 1.445 / 4 m apart."""
    cfg, k = core_of("field", 9)
    p = starts(cfg)
    at(k, p[:, 0], p[:, 1])
    room = cfg.width / 2 - cfg.robot.radius - cfg.swarm.wall_margin
    show(k, "Ok Fist L")
    assert k.spacing.tolist() == pytest.approx([room / 4] * 9)
    assert np.allclose(np.sort(first(k)[:, 1]), cfg.centre_y + (np.arange(9) - 4) * room / 4)
    assert np.allclose(first(k)[:, 0], cfg.swarm.start_x + cfg.swarm.depth / 2)  # across the centre, one row
    show(k, "Fist L")  # (stopped: the paper's cohesion) no wider than the bound
    assert k.spacing.tolist() == pytest.approx([room / 4] * 9) and k.cohesion_step.tolist() == [0] * 9


# -- return ----------------------------------------------------------------------------------
def test_the_return_drives_every_robot_straight_back_to_its_start():
    """A block 2 m on (Peace, then 13.3 s at 0.15 m/s), heading back: its places turned by 180
    degrees are its places (a full block is symmetric), so each robot keeps its lane and its
    place, and its goal is where it started (the back row on the start line)."""
    cfg, k = core_of("field", 9)
    p = starts(cfg)
    show(k, "Peace", 0.0)
    at(k, p[:, 0] + 2.0, p[:, 1], stamp=100.0)
    show(k, "Ok Ok", 2.0 / cfg.robot.v0)
    assert np.allclose(k.psi, math.pi) and np.allclose(first(k), p + [2.0, 0.0], atol=1e-9)
    assert np.allclose(last(k), p, atol=1e-9)


def test_the_return_after_a_turn_heads_for_the_start_and_arrives_in_formation():
    """testbed3's line turned left on the start line, 0.5 m along +y (Peace, 3.33 s), then home:
    straight back down (-y), the line's centre arriving on its start (0.5, 1.25), every robot
    where it stood after the turn (the line turned by 180 degrees is the line)."""
    cfg, k = core_of("testbed3")
    at(k, k.start_x, k.start_y)
    show(k, "Ok L", 0.0)
    placed = first(k).copy()
    show(k, "Peace", 0.0)
    at(k, placed[:, 0], placed[:, 1] + 0.5, stamp=100.0)
    show(k, "Ok Ok", 0.5 / cfg.robot.v0)
    assert np.allclose(k.psi, -math.pi / 2)
    assert np.allclose(first(k), placed + [0.0, 0.5], atol=1e-9)
    assert np.allclose(last(k), placed, atol=1e-9) and np.allclose(last(k).mean(axis=0), [0.5, 1.25], atol=1e-9)


# -- hold ------------------------------------------------------------------------------------
def test_hold_stops_a_moving_swarm_as_a_rule_and_the_resume_gesture_goes_on():
    cfg, k = core_of("testbed3")
    show(k, "Peace", 0.0)
    show(k, "Fist", 1.0)
    assert [MODES[int(m)] for m in k.modes] == [Mode.MOVING] * 3 and k.state(0, 1.0).armed == ["Fist"]
    show(k, "Fist", 2.0)
    assert [MODES[int(m)] for m in k.modes] == [Mode.STOPPED] * 3 and k.state(0, 2.0).cause == "Fist"
    show(k, "Peace", 3.0)
    assert [MODES[int(m)] for m in k.modes] == [Mode.MOVING] * 3


# -- one rule, both paths --------------------------------------------------------------------


@settings(deadline=None, max_examples=60)
@given(st.lists(st.one_of(step, st.tuples(st.just("gesture"), st.sampled_from(["Ok", "L", "C", "Fist"]), st.floats(0.0, 2.0))),
                max_size=40), st.booleans())
def test_any_inputs_give_the_same_decisions_with_every_behaviour(steps, predict):
    """`tests.swarm.test_kernel`'s hostile inputs, under the extended grammar: the kernel's rows
    and the agents decide the same, bit for bit."""
    play(Pair(with_grammar(load_world("field", robots=4), EXTENDED), predict), steps)


def test_a_drive_with_turns_gives_the_same_commands_all_the_way_and_ends_turned():
    """The plaza's nine robots that follow their own commands: a right turn, a left turn back, a
    slower speed, a hex, to the end of the leg; the kernel and the agents the same at every
    step. The block ends where its plan says: heading +x again, each robot at its last waypoint."""
    cfg = with_grammar(load_world("plaza"), EXTENDED)  # (12 x 12 m: room to turn)
    pair = Pair(cfg)
    poses = np.array([[a.start_x, a.path_y, 0.0] for a in pair.agents])  # (waypoint 0)
    plan = {1: ("Peace",), 20: ("Ok", "C"), 120: ("Ok", "L"), 200: ("C", "C"), 260: ("Palm", "Ok", "Fist", "C", "Peace")}
    for k in range(1, 3000):
        now = k * 0.1
        for j, g in enumerate(plan.get(k, ())):
            pair.gesture(g, now + 0.01 * j)
        if k % 2 == 1:
            pair.scan(list(range(9)), neighbours(poses), now, now)
        answers = pair.odom(list(range(9)), poses[:, 0].tolist(), poses[:, 1].tolist(), poses[:, 2].tolist(), now, now)
        v, w = np.array([answers[r][0] for r in range(9)]).T
        poses[:, 0] += v * np.cos(poses[:, 2]) * 0.1
        poses[:, 1] += v * np.sin(poses[:, 2]) * 0.1
        poses[:, 2] += w * 0.1
        if pair.kernel.done.all():
            break
    k = pair.kernel
    assert k.done.all() and all(a.done for a in pair.agents)
    assert np.allclose(k.psi, 0.0) and all(k.state(i, now).formation == "hex" for i in range(9))
    assert np.abs(poses[:, :2] - last(k)).max() < 2 * cfg.robot.accept_radius


# -- whole runs (the pymunk world, every robot's scanner and safety filter) -----------------
def run_plaza(plan: str | None = None, agents: str = "coroutine"):
    """A whole plaza run with the extended grammar: its config, its summary, each robot's last
    state and where the world last measured it (``(N, 2)``: a robot's state is published when
    its plan changes, not as it drives, and the run ends when the world judges the goal reached)."""
    import asyncio

    from hsi.config import TransportConfig
    from hsi.messages import Odom, OdomBatch, RobotState
    from hsi.nodes.run import RunOptions, run

    cfg = with_grammar(load_world("plaza", plan=plan), EXTENDED)
    last: dict[int, RobotState] = {}
    where = np.full((cfg.swarm.count, 2), np.nan)

    async def listen(bus, keys, clock):
        inbox = bus.subscribe({keys.state("*"): RobotState, keys.odom("*"): Odom, keys.odom_batch: OdomBatch}, maxsize=1 << 16)
        while True:
            _, msg = await inbox.get()
            if isinstance(msg, RobotState):
                last[msg.robot] = msg
            elif isinstance(msg, Odom):
                where[msg.robot] = msg.x, msg.y
            else:
                where[msg.robot] = np.column_stack([msg.x, msg.y])

    summary = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), agents=agents, components=(listen,))))
    return cfg, summary, [last[i] for i in range(cfg.swarm.count)], where


@pytest.mark.parametrize("agents", ["coroutine", "vector"])
def test_the_plaza_block_turns_left_and_back_on_the_spot_and_arrives_as_it_started(agents):
    """The plaza's own plan: left at 1 m, right again at 20 s, on the move. Each turn of a full
    block keeps every robot where it stands (`assign`), so the block arrives as it started, the
    same robot in every place, only moved: one vector for all of them; no collision; the goal it
    is judged by (turned with it) reached by all."""
    cfg, summary, states, where = run_plaza(agents=agents)
    assert summary["collisions"] == 0 and summary["success"] and all(summary["reached"])
    assert all(st.heading == pytest.approx(0.0, abs=1e-9) and st.formation == "grid" for st in states)
    moved = where - starts(cfg)
    assert np.abs(moved - moved.mean(axis=0)).max() < 2 * cfg.robot.accept_radius  # in formation
    assert moved.mean(axis=0)[1] > 1.0  # it went left (+y) between the turns


def test_the_plaza_block_becomes_a_wedge_and_every_robot_crosses_the_goal_line():
    cfg, summary, states, where = run_plaza("0:Peace;1:Palm,Ok,Fist,Ok,Peace")
    assert summary["success"] and summary["collisions"] == 0 and all(st.formation == "wedge" for st in states)
    x = where[:, 0]
    assert all(x.max() - xi == pytest.approx(0.0, abs=0.1) or xi < x.max() - 0.4 for xi in x)  # a V: one robot ahead
