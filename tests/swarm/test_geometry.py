import math

import numpy as np
import pytest

from hsi.config import max_spacing
from hsi.swarm.cohesion import lateral_target, next_spacing
from hsi.geometry import wrap
from hsi.swarm.controller import clip, unicycle
from hsi.swarm.grammar import Action
from hsi.swarm.rows import MANY, ONE
from hsi.swarm.waypoints import advance, waypoints


# -- waypoints (paper: x_offset = |x_i - x_d| / M, W = {(x_i + k x_offset, y_n)}) ----------
def test_waypoints_follow_the_paper():
    w = waypoints(0.5, 1.0, 2.0, 3)
    assert [c for p in w for c in p] == pytest.approx([0.5, 1.0, 1.0, 1.0, 1.5, 1.0, 2.0, 1.0])


def test_waypoints_towards_a_goal_behind():
    w = waypoints(2.0, 0.0, 1.0, 2)
    assert [p[0] for p in w] == pytest.approx([2.0, 1.5, 1.0])


def advance_one(index, x, y, path, radius=0.05, moving=True):
    """`advance` for one robot (`ONE`) on the path ``(x_i, x_offset, y_n, m)``."""
    x_i, x_offset, y_n, m = path
    return advance(index, x, y, x_i, x_offset, y_n, m, radius, moving, ONE)


def test_advance_skips_reached_waypoints_and_ends_past_the_last():
    path = (0.0, 0.02, 0.0, 3)  # waypoints at x = 0, 0.02, 0.04, 0.06
    assert advance_one(0, 0.0, 0.0, path) == 3  # the first three lie within 0.05 m
    assert advance_one(0, 0.0, 0.0, path, moving=False) == 0  # (a robot not moving keeps its index)
    assert advance_one(3, 0.5, 0.0, path) == 3
    assert advance_one(3, 0.07, 0.01, path) == 4  # past the last
    far = (0.0, 1.0, 0.0, 2)
    assert advance_one(1, 0.99, 0.01, far) == 2 and advance_one(2, 1.99, 0.01, far) == 3


def test_advance_decides_each_robot_alone():
    """N robots (`MANY`) at once: each row as that robot alone (`ONE`)."""
    index, x, moving = [0, 0, 1, 2, 0], [0.0, 0.5, 0.99, 0.0, 1.0], [True, True, True, False, True]
    rows = advance(np.array(index), np.array(x), np.zeros(5), np.zeros(5), np.ones(5), np.zeros(5), 2, 0.05,
                   np.array(moving), MANY)
    alone = [advance_one(i, xi, 0.0, (0.0, 1.0, 0.0, 2), moving=mv) for i, xi, mv in zip(index, x, moving)]
    assert rows.tolist() == alone == [1, 0, 2, 2, 0]


# -- cohesion --------------------------------------------------------------------------
def test_three_robots_match_the_papers_piecewise_rule():
    yc, s, off = 1.25, 0.6, 0.3
    before = [lateral_target(r, yc, s) for r in (-1, 0, 1)]
    after = [lateral_target(r, yc, next_spacing(s, Action.CLOSER, off, 0.1, 5.0)) for r in (-1, 0, 1)]
    # below the centre: y + y_offset; middle: unchanged; above: y - y_offset
    assert after == pytest.approx([before[0] + off, before[1], before[2] - off])
    wider = [lateral_target(r, yc, next_spacing(s, Action.FARTHER, off, 0.1, 5.0)) for r in (-1, 0, 1)]
    assert wider == pytest.approx([before[0] - off, before[1], before[2] + off])


def test_n_robots_keep_order_and_never_cross_the_centreline():
    n, yc = 10, 0.0
    s = 0.6
    for _ in range(10):  # far more C steps than the spacing allows
        s = next_spacing(s, Action.CLOSER, 0.3, 0.3, 10.0)
    ys = [lateral_target(i - (n - 1) / 2, yc, s) for i in range(n)]
    assert s == pytest.approx(0.3)
    assert all(b - a == pytest.approx(0.3) for a, b in zip(ys, ys[1:]))
    assert all(y < yc for y in ys[: n // 2]) and all(y > yc for y in ys[n // 2 :])


def test_spacing_clamps_at_both_ends():
    assert next_spacing(0.4, Action.CLOSER, 0.3, 0.3, 1.0) == pytest.approx(0.3)
    assert next_spacing(0.9, Action.FARTHER, 0.3, 0.3, 1.0) == pytest.approx(1.0)
    assert next_spacing(0.5, Action.STOP, 0.3, 0.3, 1.0) == pytest.approx(0.5)


def test_max_spacing_keeps_the_outer_robots_inside():
    # 3 robots centred at 2 in a 4 m arena, 0.15 m inset: outer at 2 +- s <= 3.85
    s = max_spacing(3, 2.0, 4.0, 0.15)
    assert s == pytest.approx(1.85)
    assert max_spacing(1, 2.0, 4.0, 0.15) == math.inf


# -- controller --------------------------------------------------------------------------
@pytest.mark.parametrize("angle, wrapped", [(0.0, 0.0), (-0.25, -0.25), (3 * math.pi / 2, -math.pi / 2),
                                            (-3 * math.pi / 2, math.pi / 2), (7.0, 7.0 - 2 * math.pi),
                                            (math.pi, math.pi), (3 * math.pi, math.pi)])  # (-pi, pi]
def test_wrap(angle, wrapped):
    assert wrap(angle) == pytest.approx(wrapped)


def test_heading_error_takes_the_short_way_round():
    ctl = unicycle(0.1, 1.0, 0.22, 2.84)
    # facing almost -x (179 deg); target straight behind at -179 deg: turn +2 deg, not -358
    v, omega = ctl((0.0, 0.0, math.radians(179)), (-1.0, -math.tan(math.radians(1))))
    assert omega == pytest.approx(math.radians(2), abs=1e-6)
    assert v == pytest.approx(0.1)


def test_outputs_saturate_at_the_burger_limits():
    ctl = unicycle(0.5, 100.0, 0.22, 2.84)
    v, omega = ctl((0.0, 0.0, 0.0), (0.0, 1.0))
    assert v == pytest.approx(0.22) and omega == pytest.approx(2.84)
    v, omega = ctl((0.0, 0.0, 0.0), (0.0, -1.0))
    assert omega == pytest.approx(-2.84)
    assert clip(-3.0, 2.0) == -2.0


def test_slow_turns_stops_forward_motion_for_a_target_beside():
    ctl = unicycle(0.15, 4.0, 0.22, 2.84, slow_turns=True)
    assert ctl((0.0, 0.0, 0.0), (0.0, 1.0))[0] == pytest.approx(0.0, abs=1e-9)
    assert ctl((0.0, 0.0, 0.0), (1.0, 0.0))[0] == pytest.approx(0.15)
