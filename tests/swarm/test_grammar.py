import math

import numpy as np
import pytest

from hsi.config import load_grammar
from hsi.messages import Mode
from hsi.swarm.grammar import GRAMMAR_MODES, Action, Machine, on_gesture, on_tick
from hsi.swarm.rows import MANY, ONE

STOPPED, ARMED, MOVING = Mode.STOPPED, Mode.ARMED, Mode.MOVING
PAPER = Machine(load_grammar())  # configs/grammars/paper.toml: the table of hsi.swarm.grammar
FIST = PAPER.shown.index(("Fist",))  # the node of a robot armed by Fist


def named(machine, acted, action, rule):
    """The action one robot took, as the table names it (None: none)."""
    if not acted:
        return None
    if action is Action.SEQUENCE:
        return Action.ARM if rule < 0 else machine.action(rule)
    return action


class Robot:
    """One robot's grammar state, as a robot's own process holds it (`ONE`: numbers)."""

    def __init__(self, mode=Mode.STOPPED, armed_at=None, machine=PAPER):
        self.machine = machine
        self.mode, self.armed_at = GRAMMAR_MODES.index(mode), math.nan if armed_at is None else armed_at
        self.node = FIST if mode is Mode.ARMED else 0

    @property
    def state(self):
        return GRAMMAR_MODES[self.mode], None if math.isnan(self.armed_at) else self.armed_at

    def gesture(self, gesture, now):
        self.mode, self.node, self.armed_at, acted, action, rule = on_gesture(
            self.machine, self.mode, self.node, self.armed_at, True, gesture, now, ONE)
        return named(self.machine, acted, action, rule)

    def tick(self, now, arm_timeout_s):
        self.mode, self.node, self.armed_at, expired = on_tick(self.mode, self.node, self.armed_at, now, arm_timeout_s, ONE)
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
        node = np.array([FIST if m is ARMED else 0 for m in modes], dtype=np.int64)
        armed_at = np.array([0.0 if m is ARMED else np.nan for m in modes])
        active = np.array([True, True, True, False, False, False])
        mode, node, armed_at, acted, action, rule = on_gesture(PAPER, mode, node, armed_at, active, gesture, 1.0, MANY)
        rule = np.broadcast_to(rule, acted.shape)
        for k, m in enumerate(modes):
            alone = robot(m)
            expected = alone.gesture(gesture, 1.0) if active[k] else None
            assert named(PAPER, acted[k], action, int(rule[k])) is expected, (gesture, k)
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


# -- any grammar (`hsi.grammar_file`): the same machine over other rules ----------------------
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from hsi.grammar_file import parse  # noqa: E402
from tests.fuzz.budget import FUZZ  # noqa: E402


def machine(*rules, stop="Palm", resume="Peace", timeout=5.0):
    """A grammar of ``rules``: (sequence, when) pairs, each a hold (the behaviour does not matter here)."""
    return Machine(parse({"stop": stop, "resume": resume, "arm_timeout_s": timeout,
                          "rule": [{"sequence": seq.split(), "behaviour": "hold", "when": when} for seq, when in rules]}, "test"))


def completed(m, gestures, state=STOPPED):
    """The rules one robot completes on ``gestures`` (by sequence), and its final mode and shown prefix."""
    r, done = Robot(state, machine=m), []
    for t, g in enumerate(gestures):
        r.mode, r.node, r.armed_at, acted, action, rule = on_gesture(m, r.mode, r.node, r.armed_at, True, g, float(t), ONE)
        if acted and action is Action.SEQUENCE and rule >= 0:
            done.append(m.rules[rule].shown)
    return done, GRAMMAR_MODES[r.mode], m.shown[r.node]


def test_a_longer_sequence_goes_step_by_step_and_junk_between_waits():
    m = machine(("Ok Fist C", "stopped"), ("Fist C", "stopped"))
    assert completed(m, ["Ok"]) == ([], Mode.ARMED, ("Ok",))
    assert completed(m, ["Ok", "Fist"]) == ([], Mode.ARMED, ("Ok", "Fist"))
    assert completed(m, ["Ok", "Fist", "C"]) == (["Ok Fist C"], Mode.STOPPED, ())  # the longer path, not Fist C
    assert completed(m, ["Ok", "L", "Fist", "C"]) == (["Ok Fist C"], Mode.STOPPED, ())  # L begins nothing: it waits
    assert completed(m, ["Fist", "C"]) == (["Fist C"], Mode.STOPPED, ())


def test_a_gesture_off_the_sequence_that_begins_a_rule_begins_it_anew():
    m = machine(("Ok L L", "stopped"), ("Fist C", "stopped"))
    assert completed(m, ["Ok", "L", "Fist", "C"]) == (["Fist C"], Mode.STOPPED, ())
    assert completed(m, ["Ok", "L", "Ok", "L", "L"]) == (["Ok L L"], Mode.STOPPED, ())
    assert completed(m, ["Fist", "Ok", "L", "L"]) == (["Ok L L"], Mode.STOPPED, ())


def test_a_one_gesture_rule_completes_at_once():
    m = machine(("Ok", "stopped"), ("Fist C", "stopped"))
    assert completed(m, ["Ok"]) == (["Ok"], Mode.STOPPED, ())
    assert completed(m, ["Fist", "Ok"]) == (["Ok"], Mode.STOPPED, ())  # (begun anew, and done)


def test_a_moving_robot_takes_only_the_rules_marked_always_and_keeps_moving():
    m = machine(("Ok L", "always"), ("Ok C", "stopped"), ("Fist C", "stopped"))
    assert completed(m, ["Ok"], MOVING) == ([], Mode.MOVING, ("Ok",))  # begun on the move: still moving
    assert completed(m, ["Ok", "L"], MOVING) == (["Ok L"], Mode.MOVING, ())
    assert completed(m, ["Ok", "C"], MOVING) == ([], Mode.MOVING, ("Ok",))  # Ok C is for a stopped swarm
    assert completed(m, ["Fist", "C"], MOVING) == ([], Mode.MOVING, ())
    assert completed(m, ["Ok", "C"], STOPPED) == (["Ok C"], Mode.STOPPED, ())
    assert completed(m, ["Ok", "Palm"], MOVING) == ([], Mode.STOPPED, ())  # the stop gesture forgets it
    assert completed(m, ["Ok", "Peace", "L"], MOVING) == (["Ok L"], Mode.MOVING, ())  # resume: a moving robot is not resumed


def test_other_stop_and_resume_gestures():
    m = machine(("Fist C", "stopped"), stop="Ok", resume="L")
    assert completed(m, ["L"]) == ([], Mode.MOVING, ())
    assert completed(m, ["L", "Palm"]) == ([], Mode.MOVING, ())  # Palm is nothing in this grammar
    assert completed(m, ["L", "Ok", "Fist", "C", "L"]) == (["Fist C"], Mode.MOVING, ())


def test_a_sequence_begun_on_the_move_expires_and_the_robot_keeps_moving():
    m = machine(("Ok L", "always"))
    mode, node, armed_at, *_ = on_gesture(m, MOVING_CODE, 0, math.nan, True, "Ok", 10.0, ONE)
    assert (mode, m.shown[node], armed_at) == (MOVING_CODE, ("Ok",), 10.0)
    assert on_tick(mode, node, armed_at, 14.9, m.arm_timeout_s, ONE) == (mode, node, armed_at, False)
    assert on_tick(mode, node, armed_at, 15.1, m.arm_timeout_s, ONE) == (MOVING_CODE, 0, pytest.approx(math.nan, nan_ok=True), True)


def test_each_step_restarts_the_timer():
    m = machine(("Ok Fist C", "stopped"))
    mode, node, armed_at = STOPPED_CODE, 0, math.nan
    for t, g in ((0.0, "Ok"), (4.0, "Fist")):
        mode, node, armed_at, *_ = on_gesture(m, mode, node, armed_at, True, g, t, ONE)
    assert on_tick(mode, node, armed_at, 8.9, 5.0, ONE)[3] is False  # 4.9 s after Fist, 8.9 s after Ok
    assert on_tick(mode, node, armed_at, 9.1, 5.0, ONE)[3] is True


STOPPED_CODE, MOVING_CODE = GRAMMAR_MODES.index(Mode.STOPPED), GRAMMAR_MODES.index(Mode.MOVING)
GESTURE = st.sampled_from(["C", "Fist", "L", "Ok", "Palm", "Peace", "None", "junk"])


@st.composite
def grammars(draw):
    """Grammars of up to five rules, none a prefix of another."""
    rules = []
    for _ in range(draw(st.integers(0, 5))):
        seq = tuple(draw(st.lists(st.sampled_from(["C", "Fist", "L", "Ok"]), min_size=1, max_size=3)))
        if all(seq[:len(r)] != r and r[:len(seq)] != seq for r, _ in rules):
            rules.append((seq, draw(st.sampled_from(["stopped", "always"]))))
    return machine(*((" ".join(s), w) for s, w in rules))


@FUZZ
@given(grammars(), st.lists(st.tuples(GESTURE, st.floats(0, 20)), max_size=12), st.lists(st.sampled_from([0, 1, 2]), min_size=1, max_size=6))
def test_rows_of_robots_take_each_their_own_transition_in_any_grammar(m, events, starts):
    """N robots as rows (`MANY`), started in any mode, hear the same gestures and ticks as N
    robots alone (`ONE`): the same state and actions, row by row."""
    n = len(starts)
    mode = np.array([0 if s == 1 else s for s in starts], dtype=np.int8)  # (armed needs a node: start stopped)
    node, armed_at = np.zeros(n, dtype=np.int64), np.full(n, np.nan)
    alone = [[int(mode[k]), 0, math.nan] for k in range(n)]
    active = np.array([k % 3 != 2 for k in range(n)])
    t = 0.0
    for g, dt in sorted(events, key=lambda e: e[1]):
        t = max(t, dt)
        mode, node, armed_at, expired = on_tick(mode, node, armed_at, t, m.arm_timeout_s, MANY)
        mode, node, armed_at, acted, action, rule = on_gesture(m, mode, node, armed_at, active, g, t, MANY)
        rule = np.broadcast_to(rule, (n,))
        for k, a in enumerate(alone):
            *a[:3], e = on_tick(*a, t, m.arm_timeout_s, ONE)
            assert bool(expired[k]) == e
            if active[k]:
                *a[:3], ok, act, r = on_gesture(m, *a, True, g, t, ONE)
                assert (bool(acted[k]), act if ok else None, r if ok else -1) == (ok, action if acted[k] else None, int(rule[k]))
            assert (int(mode[k]), int(node[k])) == (a[0], a[1]) and (armed_at[k] == a[2] or (np.isnan(armed_at[k]) and math.isnan(a[2])))
