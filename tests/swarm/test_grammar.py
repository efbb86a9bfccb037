import math

import numpy as np
import pytest

from hsi.messages import Mode
from hsi.swarm.grammar import GRAMMAR_MODES, Action, on_gesture, on_tick
from hsi.swarm.rows import MANY, ONE

STOPPED, ARMED, MOVING = Mode.STOPPED, Mode.ARMED, Mode.MOVING


class Robot:
    """One robot's grammar state, as a robot's own process holds it (`ONE`: numbers)."""

    def __init__(self, mode=Mode.STOPPED, armed_at=None):
        self.mode, self.armed_at = GRAMMAR_MODES.index(mode), math.nan if armed_at is None else armed_at

    @property
    def state(self):
        return GRAMMAR_MODES[self.mode], None if math.isnan(self.armed_at) else self.armed_at

    def gesture(self, gesture, now):
        self.mode, self.armed_at, acted, action = on_gesture(self.mode, self.armed_at, True, gesture, now, ONE)
        return action if acted else None

    def tick(self, now, arm_timeout_s):
        self.mode, self.armed_at, expired = on_tick(self.mode, self.armed_at, now, arm_timeout_s, ONE)
        return Action.EXPIRE if expired else None


def robot(mode):
    return Robot(mode, armed_at=0.0 if mode is Mode.ARMED else None)


@pytest.mark.parametrize(
    "state, gesture, mode, action",
    [
        (STOPPED, "Palm", Mode.STOPPED, None),
        (STOPPED, "Peace", Mode.MOVING, Action.RESUME),
        (STOPPED, "Fist", Mode.ARMED, Action.ARM),
        (STOPPED, "C", Mode.STOPPED, None),
        (STOPPED, "L", Mode.STOPPED, None),
        (STOPPED, "Ok", Mode.STOPPED, None),
        (STOPPED, "None", Mode.STOPPED, None),
        (ARMED, "Palm", Mode.STOPPED, None),
        (ARMED, "Peace", Mode.MOVING, Action.RESUME),
        (ARMED, "Fist", Mode.ARMED, Action.ARM),
        (ARMED, "C", Mode.STOPPED, Action.CLOSER),
        (ARMED, "L", Mode.STOPPED, Action.FARTHER),
        (ARMED, "Ok", Mode.ARMED, None),
        (ARMED, "None", Mode.ARMED, None),
        (MOVING, "Palm", Mode.STOPPED, Action.STOP),
        (MOVING, "Peace", Mode.MOVING, None),
        (MOVING, "Fist", Mode.MOVING, None),
        (MOVING, "C", Mode.MOVING, None),
        (MOVING, "L", Mode.MOVING, None),
        (MOVING, "Ok", Mode.MOVING, None),
        (MOVING, "None", Mode.MOVING, None),
    ],
)
def test_every_transition(state, gesture, mode, action):
    r = robot(state)
    got = r.gesture(gesture, now=1.0)
    assert r.state[0] is mode
    assert got is action
    assert (r.state[1] is not None) == (mode is Mode.ARMED)  # only an armed behaviour has a time


def test_each_robot_takes_its_own_transition():
    """Rows of N robots (`MANY`) in every state, one gesture: each row does what the table says
    for its own state, as one robot alone (`ONE`) does, and a row outside ``active`` keeps its state."""
    modes = [STOPPED, ARMED, MOVING, STOPPED, ARMED, MOVING]
    for gesture in ("Palm", "Peace", "Fist", "C", "L", "Ok"):
        mode = np.array([GRAMMAR_MODES.index(m) for m in modes], dtype=np.int8)
        armed_at = np.array([0.0 if m is ARMED else np.nan for m in modes])
        active = np.array([True, True, True, False, False, False])
        mode, armed_at, acted, action = on_gesture(mode, armed_at, active, gesture, 1.0, MANY)
        for k, m in enumerate(modes):
            alone = robot(m)
            expected = alone.gesture(gesture, 1.0) if active[k] else None
            assert (action if acted[k] else None) is expected, (gesture, k)
            after = alone.state if active[k] else (m, 0.0 if m is ARMED else None)
            assert (GRAMMAR_MODES[int(mode[k])], None if np.isnan(armed_at[k]) else float(armed_at[k])) == after


@pytest.mark.parametrize("junk", ["", "palm", "Thumbs", "PEACE", "c"])
def test_junk_changes_nothing(junk):
    for state in (STOPPED, ARMED, MOVING):
        r = robot(state)
        before = r.state
        assert r.gesture(junk, now=1.0) is None and r.state == before


def run_chain(gestures, state=STOPPED):
    r, actions = robot(state), []
    for t, g in enumerate(gestures):
        actions.append(r.gesture(g, now=float(t)))
    return r, actions


def test_chain_applies_two_steps_then_resumes():
    state, actions = run_chain(["Peace", "Palm", "Fist", "C", "Fist", "C", "Peace"])
    assert [a for a in actions if a in (Action.CLOSER, Action.FARTHER)] == [Action.CLOSER, Action.CLOSER]
    assert state.state[0] is Mode.MOVING


def test_modifier_needs_fist_each_time():
    _, actions = run_chain(["Palm", "Fist", "C", "C", "L"])
    assert actions.count(Action.CLOSER) == 1 and Action.FARTHER not in actions


def test_cohesion_cannot_change_while_moving():
    _, actions = run_chain(["Peace", "Fist", "C", "L"])
    assert actions == [Action.RESUME, None, None, None]


def test_armed_behaviour_expires():
    r = robot(STOPPED)
    r.gesture("Fist", now=10.0)
    assert r.tick(now=14.9, arm_timeout_s=5.0) is None and r.state == (Mode.ARMED, 10.0)
    assert r.tick(now=15.1, arm_timeout_s=5.0) is Action.EXPIRE
    assert r.state == (Mode.STOPPED, None)
    assert r.gesture("C", now=15.2) is None  # too late: C alone does nothing


def test_refist_restarts_the_timer():
    r = robot(STOPPED)
    r.gesture("Fist", now=0.0)
    r.gesture("Fist", now=4.0)
    assert r.tick(now=8.0, arm_timeout_s=5.0) is None
    assert r.tick(now=9.5, arm_timeout_s=5.0) is Action.EXPIRE


def test_tick_does_nothing_unless_armed():
    for state in (STOPPED, MOVING):
        r = robot(state)
        assert r.tick(now=1e9, arm_timeout_s=1.0) is None and r.state == (state, None)
