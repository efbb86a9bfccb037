"""The gesture grammar (paper, Section II-B, as a file: `hsi.grammar_file`): a sequence machine,
run inside every robot.

A robot is ``stopped`` (the start state: it waits for the resume gesture), ``moving``, or
``armed``: stopped with the beginning of some rule's sequence shown. A rule's sequence is shown
one gesture at a time; each gesture takes the robot one step along it, and the last one
completes the rule (its behaviour, `hsi.swarm.behaviours`, is applied). With the paper's
grammar (``configs/grammars/paper.toml``: Palm stops, Peace resumes, Fist C closer, Fist L
farther) this is the table:

| state   | Palm          | Peace           | Fist           | C                  | L                   |
|---------|---------------|-----------------|----------------|--------------------|---------------------|
| stopped | stopped       | moving (RESUME) | armed (ARM)    | -                  | -                   |
| armed   | stopped       | moving (RESUME) | armed (re-arm) | stopped (CLOSER)   | stopped (FARTHER)   |
| moving  | stopped (STOP)| -               | -              | -                  | -                   |

In general, for a gesture ``g`` (each robot its own transition):

- the grammar's stop gesture: stopped, the sequence begun forgotten (STOP if it was moving);
- its resume gesture: a robot not moving goes, the sequence begun forgotten (RESUME);
- a gesture that continues the sequence begun (the robot's *node* in the tree of the rules'
  sequences has a child ``g``) takes that step; one that does not, but begins a rule, begins it
  anew (ARM: a re-arm); one that completes a rule applies it, forgets the sequence and leaves
  an armed robot stopped, a moving one moving. A robot that moves only takes the steps of
  rules marked ``when = "always"`` (it keeps moving while they are shown); the others wait for
  it to stop, as the paper's do;
- anything else (``Ok`` and ``None`` in the paper's grammar, or any unknown label) changes
  nothing.

The emergency stop and the console's Resume are no gestures: they are `stop` and `resume`, the
transitions of the grammar's stop and resume gestures, given to every robot whatever gestures
the grammar names (`hsi.swarm.core.SwarmCore.on_estop`, `on_resume`).

A sequence begun that sees no next gesture within the grammar's ``arm_timeout_s`` expires: the
robot forgets it, an armed robot is stopped again (EXPIRE). So Palm, Fist, C, Fist, C, Peace
applies two cohesion steps and then resumes.

The state is three row values (`hsi.swarm.rows`: arrays of N robots, or one robot's numbers):
``mode``, a code (`STOPPED`, `ARMED`, `MOVING`), ``node``, where in the tree of sequences the
robot is (0: no sequence begun), and ``armed_at``, when the latest gesture of the sequence came
(nan: none begun). The tables of the tree are built once per grammar (`Machine`); each gesture
costs a lookup per robot, the same numpy operations whatever the number of rules.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from hsi.grammar_file import SHOWN, Cohesion, Formation, Grammar, Hold, Return, Rule, Speed, Turn
from hsi.messages import Mode
from hsi.swarm.rows import MANY, Rows

STOPPED, ARMED, MOVING = 0, 1, 2
"""The codes of a ``mode`` array."""
GRAMMAR_MODES = (Mode.STOPPED, Mode.ARMED, Mode.MOVING)  # by code


class Action(str, Enum):
    STOP = "stop"
    RESUME = "resume"
    ARM = "arm"  # a step of a sequence that does not complete it
    SEQUENCE = "sequence"  # the gesture is a step of some rule's sequence: ARM, or a rule completed (`Machine.action`)
    EXPIRE = "expire"
    CLOSER = "closer"  # cohesion: neighbours closer (the paper's C)
    FARTHER = "farther"  # cohesion: neighbours farther apart (the paper's L)
    TURN = "turn"
    SPEED = "speed"
    FORMATION = "formation"
    RETURN = "return"
    HOLD = "hold"


_ACTIONS = {Turn: Action.TURN, Speed: Action.SPEED, Formation: Action.FORMATION, Return: Action.RETURN, Hold: Action.HOLD}


class Machine:
    """A grammar's sequence machine: the tree of its rules' sequences as tables.

    Node 0 is the root (nothing begun); every proper prefix of a sequence and every whole
    sequence is a node. ``step[g]`` is, for every node, the node gesture ``g`` leads to (-1: none),
    for a stopped robot (every rule) and for a moving one (the rules marked ``always``);
    ``rule_of[node]`` the rule a node completes (-1: a prefix)."""

    def __init__(self, grammar: Grammar) -> None:
        self.grammar = grammar
        self.rules: tuple[Rule, ...] = grammar.rules
        self.stop, self.resume, self.arm_timeout_s = grammar.stop, grammar.resume, grammar.arm_timeout_s
        nodes: dict[tuple[str, ...], int] = {(): 0}
        moving: set[int] = {0}  # nodes on the way to a rule a moving robot takes
        for r in self.rules:
            for k in range(1, len(r.sequence) + 1):
                n = nodes.setdefault(r.sequence[:k], len(nodes))
                if r.when == "always":
                    moving.add(n)
        self.shown = list(nodes)  # node -> the gestures shown so far
        self.rule_of = [-1] * len(nodes)
        for k, r in enumerate(self.rules):
            self.rule_of[nodes[r.sequence]] = k
        self.step: dict[str, tuple[tuple[int, ...], tuple[int, ...]]] = {}
        for g in SHOWN:
            stopped = tuple(nodes.get((*prefix, g), -1) for prefix in self.shown)
            self.step[g] = (stopped, tuple(n if n in moving else -1 for n in stopped))
        self._arrays = {g: tuple(np.array(t, dtype=np.int64) for t in ts) for g, ts in self.step.items()}
        self._rule_of = np.array(self.rule_of, dtype=np.int64)

    def action(self, rule: int) -> Action:
        """What completing rule ``rule`` does, as an `Action` (cohesion: CLOSER or FARTHER)."""
        r = self.rules[rule]
        if isinstance(r, Cohesion):
            return Action.CLOSER if r.direction == "closer" else Action.FARTHER
        return _ACTIONS[type(r)]

    def tables(self, gesture: str, xp: Rows):
        """``(stopped, moving, rule_of)`` for ``gesture``, as ``xp`` indexes them by row values
        (arrays for `MANY`, tuples for `ONE`); None for a gesture of no rule."""
        if gesture not in self.step:
            return None
        if xp is MANY:
            return (*self._arrays[gesture], self._rule_of)
        return (*self.step[gesture], self.rule_of)


def on_gesture(machine: Machine, mode, node, armed_at, active, gesture: str, now: float, xp: Rows = MANY):
    """The transition for one gesture event at time ``now`` (s), for every robot of ``active``
    (the others keep their state): ``(mode, node, armed_at, acted, action, rule)``: the new
    state, which robots took the action, and the action: STOP or RESUME (the same for all of
    them: it is the gesture's), SEQUENCE (``rule``, per robot, is the rule it completed, -1 where
    it took a step of a sequence, ARM), or None (the gesture changes nothing)."""
    nan = float("nan")
    where = xp.where
    if gesture == machine.stop:
        return (*stop(mode, node, armed_at, active, xp), Action.STOP, -1)
    if gesture == machine.resume:
        return (*resume(mode, node, armed_at, active, xp), Action.RESUME, -1)
    tables = machine.tables(gesture, xp)
    if tables is None:
        return mode, node, armed_at, active & False, None, -1
    stopped, moving_step, rule_of = tables
    moving = mode == MOVING
    nxt = where(moving, moving_step[node], stopped[node])  # the next step of the sequence begun
    nxt = where(nxt >= 0, nxt, where(moving, moving_step[0], stopped[0]))  # or a sequence begun anew
    acted = active & (nxt >= 0)
    if not xp.any(acted):
        return mode, node, armed_at, acted, Action.SEQUENCE, -1
    rule = where(acted, rule_of[nxt], -1)  # (nxt -1 reads the last entry; not acted, so not used)
    done = rule >= 0
    begun = acted & xp.not_(done)
    node = where(begun, nxt, where(done, 0, node))
    armed_at = where(begun, now, where(done, nan, armed_at))
    mode = where(begun & xp.not_(moving), ARMED, where(done & (mode == ARMED), STOPPED, mode))
    return mode, node, armed_at, acted, Action.SEQUENCE, rule


def stop(mode, node, armed_at, active, xp: Rows = MANY):
    """Every robot of ``active`` stops, the sequence begun forgotten (the grammar's stop gesture,
    or the emergency stop, whatever gesture the grammar stops on): ``(mode, node, armed_at,
    acted)``; only a moving robot acted (STOP)."""
    nan = float("nan")
    where = xp.where
    return where(active, STOPPED, mode), where(active, 0, node), where(active, nan, armed_at), active & (mode == MOVING)


def resume(mode, node, armed_at, active, xp: Rows = MANY):
    """Every robot of ``active`` that is not moving goes, the sequence begun forgotten (the
    grammar's resume gesture, or the console's Resume): ``(mode, node, armed_at, acted)`` (RESUME)."""
    nan = float("nan")
    where = xp.where
    acted = active & (mode != MOVING)
    return where(acted, MOVING, mode), where(acted, 0, node), where(acted, nan, armed_at), acted


def on_tick(mode, node, armed_at, now: float, arm_timeout_s: float, xp: Rows = MANY):
    """Expire every sequence begun whose latest gesture came more than ``arm_timeout_s`` ago:
    ``(mode, node, armed_at, expired)``, the new state and the robots whose sequence expired
    (Action.EXPIRE; an armed one is stopped again, a moving one keeps moving)."""
    expired = now - armed_at > arm_timeout_s  # (nan: none begun, never)
    if not xp.any(expired):
        return mode, node, armed_at, expired
    return (xp.where(expired & (mode == ARMED), STOPPED, mode), xp.where(expired, 0, node),
            xp.where(expired, float("nan"), armed_at), expired)
