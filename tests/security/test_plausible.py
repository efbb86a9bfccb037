"""The plausibility gate: a table of poses it must admit or refuse, and the two attacks of the
issue (absurd odometry beside the real one; a tracker that confuses two markers)."""

import pytest

from hsi.config import load_world
from hsi.messages import Odom
from hsi.swarm.plausible import Limits, PlausibilityGate, Reason

# arena 2.5 x 2.5 m with 0.5 m margin; 0.22 m/s x 2 = 0.44 m/s, plus 0.05 m of noise;
# stamps up to 0.5 s ahead and 5 s behind the receiver's clock
L = Limits(arena=(0.0, 2.5, 0.0, 2.5), max_speed=0.22)


def odom(x=1.0, y=1.0, stamp=10.0):
    return Odom(robot=0, stamp=stamp, x=x, y=y, theta=0.0)


@pytest.mark.parametrize(
    "pose, now, reason",
    [
        (odom(), 10.0, None),
        (odom(x=2.99), 10.0, None),
        (odom(x=3.01), 10.0, Reason.OUTSIDE),
        (odom(x=-0.49), 10.0, None),
        (odom(y=-0.51), 10.0, Reason.OUTSIDE),
        (odom(x=1e308), 10.0, Reason.OUTSIDE),
        (odom(y=-1e308), 10.0, Reason.OUTSIDE),
        (odom(stamp=10.4), 10.0, None),
        (odom(stamp=10.6), 10.0, Reason.FUTURE),
        (odom(stamp=1e308), 10.0, Reason.FUTURE),
        (odom(stamp=5.1), 10.0, None),
        (odom(stamp=4.9), 10.0, Reason.OLD),
        (odom(stamp=-1e308), 10.0, Reason.OLD),
    ],
)
def test_a_first_pose_is_judged_on_the_arena_and_its_stamp(pose, now, reason):
    assert PlausibilityGate(L).check(pose, now) == reason


@pytest.mark.parametrize(
    "pose, reason",
    [
        (odom(x=1.09, stamp=10.1), None),  # 0.09 m in 0.1 s: within 0.44 * 0.1 + 0.05 = 0.094 m
        (odom(x=1.10, stamp=10.1), Reason.JUMP),  # 0.1 m
        (odom(x=1.0, y=1.6, stamp=10.1), Reason.JUMP),  # the neighbour's place, 0.6 m away
        (odom(x=1.48, stamp=11.0), None),  # 0.48 m in 1 s: within 0.44 + 0.05 = 0.49 m
        (odom(x=1.50, stamp=11.0), Reason.JUMP),  # 0.50 m
        (odom(stamp=10.0), Reason.REPLAY),
        (odom(stamp=9.9), Reason.REPLAY),
    ],
)
def test_a_next_pose_is_judged_against_the_last_admitted_one(pose, reason):
    gate = PlausibilityGate(L)
    assert gate.admit(odom(), 10.0)
    assert gate.check(pose, pose.stamp) == reason


def test_refusals_are_counted_by_reason_and_leave_the_last_pose_alone():
    gate = PlausibilityGate(L)
    assert gate.admit(odom(), 10.0)
    assert not gate.admit(odom(x=1e308), 10.05)
    assert not gate.admit(odom(x=2.0, stamp=10.1), 10.1)  # 1 m in 0.1 s
    assert not gate.admit(odom(stamp=1e308), 10.1)
    assert gate.refused == {Reason.OUTSIDE: 1, Reason.JUMP: 1, Reason.FUTURE: 1} and gate.total_refused == 3
    assert gate.last == odom()


def test_a_robot_really_moved_is_admitted_again_once_it_could_have_got_there():
    gate = PlausibilityGate(L)
    gate.admit(odom(x=0.5), 10.0)
    moved = [odom(x=1.5, stamp=10.0 + 0.1 * k) for k in range(1, 40)]  # 1 m away, from now on
    admitted = [m.stamp for m in moved if gate.admit(m, m.stamp)]
    # 1 m needs (1 - 0.05) / 0.44 = 2.16 s at the bound: the first pose at or after 12.2 s
    assert admitted and abs(admitted[0] - 12.2) < 1e-9
    assert all(gate.check(odom(x=1.5, stamp=t + 0.1), t + 0.1) is None for t in admitted[-1:])


def test_the_issue_attack_absurd_odometry_beside_the_real_one():
    """20 Hz of x = 1e308, stamp = 1e308 beside a real robot moving at 0.15 m/s at 10 Hz."""
    gate = PlausibilityGate(Limits.from_world(load_world("testbed3")))
    real, fake = 0, 0
    for k in range(200):  # 20 s
        t = 100.0 + 0.05 * k
        if k % 2 == 0:
            real += gate.admit(Odom(robot=0, stamp=t, x=0.5 + 0.15 * (t - 100), y=0.65, theta=0.0), t)
        fake += gate.admit(Odom(robot=0, stamp=1e308, x=1e308, y=1e308, theta=0.0), t)
    assert real == 100 and fake == 0
    assert gate.refused == {Reason.OUTSIDE: 200}


def test_a_tracker_that_swaps_two_markers_for_a_frame():
    gate = PlausibilityGate(Limits.from_world(load_world("testbed3")))
    poses = [(0.5 + 0.015 * k, 0.65) for k in range(30)]
    poses[12] = (0.5 + 0.015 * 12, 1.25)  # robot 1's place, 0.6 m to the side
    admitted = [gate.admit(Odom(robot=0, stamp=0.1 * k, x=x, y=y, theta=0.0), 0.1 * k) for k, (x, y) in enumerate(poses)]
    assert admitted == [k != 12 for k in range(30)]
    assert gate.refused == {Reason.JUMP: 1}


def test_limits_come_from_the_world():
    w = load_world("testbed3")
    lim = Limits.from_world(w)
    assert lim.arena == (0.0, w.arena.length, 0.0, w.width) and lim.max_speed == w.robot.max_v
    with pytest.raises(ValueError):
        Limits(arena=(0, 1, 0, 1), max_speed=float("nan"))
