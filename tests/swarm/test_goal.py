"""The goal a run is judged by (`hsi.swarm.goal`): the world's until a turn or a return moves the
plan, then the plan's goal line and lanes, worked out by hand for plaza's 3 x 3 block.

plaza: back row on x = 3 m about y = 6 m, 0.6 m apart both ways (depth D = 1.2 m), goal line
x = 8 m, v0 = 0.15 m/s, goal tolerance 0.08 m; the widest rank is 1, so the lanes reach
1 * 0.6 + 0.3 = 0.9 m either side of the centre line."""

import numpy as np
import pytest

from hsi.config import load_grammar, load_world, with_grammar
from hsi.swarm.goal import PlannedGoal

EXTENDED = load_grammar("extended")


@pytest.fixture
def plaza():
    return with_grammar(load_world("plaza"), EXTENDED)


def poses(*xy):
    return np.array([(x, y, 0.0) for x, y in xy])


def judged(goal, *xy):
    """Which of the first robots, at ``xy``, have reached ``goal`` (the others of the nine at the origin)."""
    return goal.reached(poses(*xy, *[(0.0, 0.0)] * (9 - len(xy)))).tolist()[:len(xy)]


def test_before_any_turn_the_goal_is_the_worlds_exactly(plaza):
    goal = PlannedGoal(plaza)
    p = np.random.default_rng(0).uniform([0, 0, -3], [12, 12, 3], size=(9, 3))
    p[:, 0] = np.linspace(7.9, 8.1, 9)  # about the goal line, within and beyond the tolerance
    assert goal.reached(p).tolist() == plaza.reached(p).tolist()
    # cohesion and a resume keep the goal line (the plan's direction, end and centre line stay)
    goal.follow([(0.0, "Peace"), (1.0, "Palm"), (1.5, "Fist"), (2.0, "C"), (2.5, "Peace")], [])
    assert goal.reached(p).tolist() == plaza.reached(p).tolist()
    assert goal.describe() == {"kind": "line", "heading_deg": 0.0, "through": [8.0, 0.0], "commands": 5, "moved": False}


def test_a_turn_left_moves_the_goal_line_and_its_lanes(plaza):
    """Turned at t = 2 s: the back row's plan is at 3 + 0.15 * 2 = 3.3 m, the planned centre at
    (3.9, 6); the leg keeps its 8 - 3.3 = 4.7 m: the back row's end is y = 6 - 0.6 + 4.7 = 10.1 m,
    the lanes x = 3.9 -+ 0.9 m."""
    goal = PlannedGoal(plaza)
    goal.follow([(0.0, "Peace"), (1.0, "Ok"), (2.0, "L")], [])
    d = goal.describe()
    assert d["heading_deg"] == 90.0 and d["moved"]
    assert d["through"] == pytest.approx([0.0, 10.1]) and d["centre"] == pytest.approx([3.9, 10.1])
    assert d["half_width_m"] == pytest.approx(0.9)
    got = judged(goal, (3.9, 10.05), (3.9, 9.99), (4.75, 10.3), (4.85, 10.3), (3.05, 10.03), (9.0, 6.0))
    assert got == [True, False, True, False, True, False]  # (the last: past the old goal line only)


def test_an_emergency_stop_holds_the_plan_back(plaza):
    """Stopped at 1 s, turned at 4 s: the plan's back row stood at 3.15 m from 1 s: the centre
    (3.75, 6), the leg's 4.85 m left: the end y = 10.25 m, the lanes x = 3.75 -+ 0.9 m."""
    goal = PlannedGoal(plaza)
    goal.follow([(0.0, "Peace"), (3.0, "Ok"), (4.0, "L")], [(1.0, "stop")])
    assert goal.describe()["through"] == pytest.approx([0.0, 10.25])
    assert judged(goal, (3.75, 10.18), (3.75, 10.16), (2.8, 10.3), (2.9, 10.3)) == [True, False, False, True]


def test_the_return_heads_for_the_start_line(plaza):
    """Return at 2 s: from the centre (3.9, 6) towards the start's centre (3.6, 6): heading 180
    degrees, 0.3 m to go; the back row's end is where the centre arrives less D/2: x = 4.2 m,
    reached at x <= 4.2 + 0.08 m."""
    goal = PlannedGoal(plaza)
    goal.follow([(0.0, "Peace"), (1.0, "Ok"), (2.0, "Ok")], [])
    d = goal.describe()
    assert d["heading_deg"] == pytest.approx(180.0) and d["through"] == pytest.approx([4.2, 0.0], abs=1e-9)
    assert judged(goal, (4.25, 6.0), (4.3, 6.0), (4.0, 6.85), (4.0, 4.9)) == [True, False, True, False]


def test_a_robot_that_reached_its_goal_keeps_the_plan_it_had(plaza):
    goal = PlannedGoal(plaza)
    goal.done(0, 1)  # robot 0 was done after Peace: the turn did not reach it
    goal.follow([(0.0, "Peace"), (1.0, "Ok"), (2.0, "L")], [])
    p = poses(*[(8.0, 6.0)] * 9)
    assert goal.reached(p).tolist() == [True] + [False] * 8


def test_a_time_said_later_computes_the_plan_again(plaza):
    """The operator's event's stamp first, then the robots' own time of applying it: the same
    plan as told the robots' time from the start."""
    a, b = PlannedGoal(plaza), PlannedGoal(plaza)
    a.follow([(0.0, "Peace"), (1.0, "Ok"), (1.9667, "L")], [])
    a.follow([(0.0, "Peace"), (1.0, "Ok"), (2.0, "L")], [])
    b.follow([(0.0, "Peace"), (1.0, "Ok"), (2.0, "L")], [])
    assert a.describe() == b.describe() and a.describe()["through"] == pytest.approx([0.0, 10.1])


def test_a_grammar_without_the_turn_and_a_goal_region_keep_the_worlds_goal(plaza):
    paper = PlannedGoal(load_world("plaza"))  # Ok L is no rule of the paper's grammar
    paper.follow([(0.0, "Peace"), (1.0, "Ok"), (2.0, "L")], [])
    p = poses(*[(8.0, 6.0)] * 9)
    assert not paper.describe()["moved"] and paper.reached(p).all()
    corridor = load_world("corridor")  # its goal region is where its turn leads
    region = PlannedGoal(corridor)
    region.follow([(0.0, "Peace"), (1.0, "Ok"), (2.0, "L")], [])
    q = poses((3.0, 3.0), (3.0, 2.0), (5.9, 1.2))  # (the corridor's three robots)
    assert region.reached(q).tolist() == corridor.reached(q).tolist() == [True, False, False]
    assert region.describe()["kind"] == "region"
