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

The state is two row values (`hsi.swarm.rows`: arrays of N robots, or one robot's numbers):
``mode``, a code (`STOPPED`, `ARMED`, `MOVING`), and ``armed_at``, when Fist armed the cohesion
behaviour (nan: not armed). Each robot takes its own transition; the functions return the new
state and which robots took the gesture's action.
"""

from __future__ import annotations

from enum import Enum

from hsi.messages import Mode
from hsi.swarm.rows import MANY, Rows

STOPPED, ARMED, MOVING = 0, 1, 2
"""The codes of a ``mode`` array."""
GRAMMAR_MODES = (Mode.STOPPED, Mode.ARMED, Mode.MOVING)  # by code


class Action(str, Enum):
    STOP = "stop"
    RESUME = "resume"
    ARM = "arm"
    CLOSER = "closer"  # C: increase cohesion (neighbours closer)
    FARTHER = "farther"  # L: decrease cohesion (neighbours farther apart)
    EXPIRE = "expire"


def on_gesture(mode, armed_at, active, gesture: str, now: float, xp: Rows = MANY):
    """The table's transition for one gesture event at time ``now`` (s), for every robot of
    ``active`` (the others keep their state): ``(mode, armed_at, acted, action)``, the new state,
    which robots took the action, and the action (the same for all of them: it is the gesture's)."""
    nan = float("nan")
    if gesture == "Palm":  # every active robot stops; only a moving one takes an action
        return xp.where(active, STOPPED, mode), xp.where(active, nan, armed_at), active & (mode == MOVING), Action.STOP
    if gesture in ("Peace", "Fist"):
        acted = active & (mode != MOVING)
        if gesture == "Peace":
            return xp.where(acted, MOVING, mode), xp.where(acted, nan, armed_at), acted, Action.RESUME
        return xp.where(acted, ARMED, mode), xp.where(acted, now, armed_at), acted, Action.ARM
    if gesture in ("C", "L"):
        acted = active & (mode == ARMED)
        return (xp.where(acted, STOPPED, mode), xp.where(acted, nan, armed_at), acted,
                Action.CLOSER if gesture == "C" else Action.FARTHER)
    return mode, armed_at, active & False, None


def on_tick(mode, armed_at, now: float, arm_timeout_s: float, xp: Rows = MANY):
    """Expire every armed behaviour that has waited longer than ``arm_timeout_s``:
    ``(mode, armed_at, expired)``, the new state and the robots whose behaviour expired
    (Action.EXPIRE)."""
    expired = (mode == ARMED) & (now - armed_at > arm_timeout_s)  # (nan: never)
    if not xp.any(expired):
        return mode, armed_at, expired
    return xp.where(expired, STOPPED, mode), xp.where(expired, float("nan"), armed_at), expired
