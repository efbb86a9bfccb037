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

The state is two arrays, one entry per robot (one robot: arrays of one): ``mode``, a code
(`STOPPED`, `ARMED`, `MOVING`), and ``armed_at``, when Fist armed the cohesion behaviour (nan:
not armed). Each robot takes its own transition; the functions update the arrays in place and
return which robots took the gesture's action.
"""

from __future__ import annotations

from enum import Enum

import numpy as np

from hsi.messages import Mode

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


def initial(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``mode`` and ``armed_at`` of ``n`` robots that have seen nothing yet: stopped."""
    return np.full(n, STOPPED, dtype=np.int8), np.full(n, np.nan)


def on_gesture(mode: np.ndarray, armed_at: np.ndarray, active: np.ndarray, gesture: str,
               now: float) -> tuple[np.ndarray, Action | None]:
    """The table's transition for one gesture event at time ``now`` (s), for every robot of the
    mask ``active`` (the others keep their state): the mask of the robots that took the action,
    and the action (the same for all of them: it is the gesture's)."""
    if gesture == "Palm":  # every active robot stops; only a moving one takes an action
        acted = active & (mode == MOVING)
        mode[active], armed_at[active] = STOPPED, np.nan
        return acted, Action.STOP
    if gesture == "Peace":
        acted = active & (mode != MOVING)
        mode[acted], armed_at[acted] = MOVING, np.nan
        return acted, Action.RESUME
    if gesture == "Fist":
        acted = active & (mode != MOVING)
        mode[acted], armed_at[acted] = ARMED, now
        return acted, Action.ARM
    if gesture in ("C", "L"):
        acted = active & (mode == ARMED)
        mode[acted], armed_at[acted] = STOPPED, np.nan
        return acted, Action.CLOSER if gesture == "C" else Action.FARTHER
    return np.zeros(len(mode), dtype=bool), None


def on_tick(mode: np.ndarray, armed_at: np.ndarray, now: float, arm_timeout_s: float) -> np.ndarray:
    """Expire every armed behaviour that has waited longer than ``arm_timeout_s``: the mask of
    the robots whose behaviour expired (Action.EXPIRE)."""
    expired = (mode == ARMED) & (now - armed_at > arm_timeout_s)  # (nan: never)
    mode[expired], armed_at[expired] = STOPPED, np.nan
    return expired
