import pytest

from hsi.messages import Mode
from hsi.swarm.grammar import Action, GrammarState, on_gesture, on_tick

STOPPED, ARMED, MOVING = GrammarState(Mode.STOPPED), GrammarState(Mode.ARMED, armed_at=0.0), GrammarState(Mode.MOVING)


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
    new, got = on_gesture(state, gesture, now=1.0)
    assert new.mode is mode
    assert got is action


@pytest.mark.parametrize("junk", ["", "palm", "Thumbs", "PEACE", "c"])
def test_junk_changes_nothing(junk):
    for state in (STOPPED, ARMED, MOVING):
        assert on_gesture(state, junk, now=1.0) == (state, None)


def run_chain(gestures, state=STOPPED):
    actions = []
    for t, g in enumerate(gestures):
        state, action = on_gesture(state, g, now=float(t))
        actions.append(action)
    return state, actions


def test_chain_applies_two_steps_then_resumes():
    state, actions = run_chain(["Peace", "Palm", "Fist", "C", "Fist", "C", "Peace"])
    assert [a for a in actions if a in (Action.CLOSER, Action.FARTHER)] == [Action.CLOSER, Action.CLOSER]
    assert state.mode is Mode.MOVING


def test_modifier_needs_fist_each_time():
    _, actions = run_chain(["Palm", "Fist", "C", "C", "L"])
    assert actions.count(Action.CLOSER) == 1 and Action.FARTHER not in actions


def test_cohesion_cannot_change_while_moving():
    _, actions = run_chain(["Peace", "Fist", "C", "L"])
    assert actions == [Action.RESUME, None, None, None]


def test_armed_behaviour_expires():
    armed, _ = on_gesture(STOPPED, "Fist", now=10.0)
    assert on_tick(armed, now=14.9, arm_timeout_s=5.0) == (armed, None)
    expired, action = on_tick(armed, now=15.1, arm_timeout_s=5.0)
    assert expired.mode is Mode.STOPPED and action is Action.EXPIRE
    assert on_gesture(expired, "C", now=15.2)[1] is None  # too late: C alone does nothing


def test_refist_restarts_the_timer():
    armed, _ = on_gesture(STOPPED, "Fist", now=0.0)
    rearmed, _ = on_gesture(armed, "Fist", now=4.0)
    assert on_tick(rearmed, now=8.0, arm_timeout_s=5.0)[1] is None
    assert on_tick(rearmed, now=9.5, arm_timeout_s=5.0)[1] is Action.EXPIRE


def test_tick_does_nothing_unless_armed():
    for state in (STOPPED, MOVING):
        assert on_tick(state, now=1e9, arm_timeout_s=1.0) == (state, None)
