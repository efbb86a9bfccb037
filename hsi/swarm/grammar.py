"""The gesture grammar (paper, Section II-B): a small state machine, run inside every robot.

| state   | Palm          | Peace           | Fist           | C                  | L                   |
|---------|---------------|-----------------|----------------|--------------------|---------------------|
| stopped | stopped       | moving (RESUME) | armed (ARM)    | -                  | -                   |
| armed   | stopped       | moving (RESUME) | armed (re-arm) | stopped (CLOSER)   | stopped (FARTHER)   |
| moving  | stopped (STOP)| -               | -              | -                  | -                   |

``-`` means the gesture changes nothing; so do ``Ok``, ``None`` and anything unknown. Robots
start stopped and wait for Peace. An armed behaviour that sees no C or L within the timeout
expires back to stopped (EXPIRE). A chain such as Palm, Fist, C, Fist, C, Peace therefore
applies two cohesion steps and then resumes.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from hsi.messages import Mode


class Action(str, Enum):
    STOP = "stop"
    RESUME = "resume"
    ARM = "arm"
    CLOSER = "closer"  # C: increase cohesion (neighbours closer)
    FARTHER = "farther"  # L: decrease cohesion (neighbours farther apart)
    EXPIRE = "expire"


@dataclass(frozen=True)
class GrammarState:
    mode: Mode = Mode.STOPPED  # only STOPPED, ARMED or MOVING
    armed_at: float | None = None  # s, when Fist armed the cohesion behaviour


def on_gesture(state: GrammarState, gesture: str, now: float) -> tuple[GrammarState, Action | None]:
    """The grammar's transition for one gesture event at time ``now`` (s)."""
    if gesture == "Palm":
        action = Action.STOP if state.mode is Mode.MOVING else None
        return GrammarState(Mode.STOPPED), action
    if gesture == "Peace" and state.mode is not Mode.MOVING:
        return GrammarState(Mode.MOVING), Action.RESUME
    if gesture == "Fist" and state.mode is not Mode.MOVING:
        return GrammarState(Mode.ARMED, armed_at=now), Action.ARM
    if state.mode is Mode.ARMED and gesture in ("C", "L"):
        return GrammarState(Mode.STOPPED), Action.CLOSER if gesture == "C" else Action.FARTHER
    return state, None


def on_tick(state: GrammarState, now: float, arm_timeout_s: float) -> tuple[GrammarState, Action | None]:
    """Expire an armed behaviour that has waited longer than ``arm_timeout_s``."""
    if state.mode is Mode.ARMED and state.armed_at is not None and now - state.armed_at > arm_timeout_s:
        return GrammarState(Mode.STOPPED), Action.EXPIRE
    return state, None
