"""A plausibility gate for one robot's odometry: refuse what the robot cannot have done.

Access control stops a rogue publisher, not a glitching source: an overhead tracker that
confuses two markers makes a robot jump across the arena, a clock that is off stamps a pose in
the future. Each consumer of robots' odometry (the robots' decisions, `hsi.swarm.core`; the
operator's progress trigger) keeps a `GateRows`, one row per robot; `check` says why a pose is
refused, `admit` also counts the refusal or remembers the pose. `PlausibilityGate` is one row
of it for a receiver that judges one robot's `Odom` at a time. Pure: no I/O, no clock of its own
(the receiver passes its ``now``, in the same time base as the stamps).

A pose is refused, in this order, when:

| reason    | condition (``L`` = `Limits`, ``p`` = the last admitted pose)                              |
|-----------|--------------------------------------------------------------------------------------------|
| `outside` | ``x`` or ``y`` beyond the arena by more than ``L.arena_margin`` (m)                         |
| `future`  | ``stamp > now + L.max_ahead_s`` (the sender's clock is ahead, or the stamp is forged)       |
| `old`     | ``stamp < now - L.max_age_s``                                                               |
| `replay`  | ``stamp <= p.stamp`` (not newer than what was admitted)                                     |
| `jump`    | ``|(x, y) - p| > L.max_speed * L.speed_margin * (stamp - p.stamp) + L.jump_slack``            |

Values need no finiteness check here: `hsi.messages` refuses non-finite numbers. The `jump`
bound grows with the time since the last admitted pose, so a robot that really was moved (by
hand, or a restarted tracker) is admitted again after ``distance / (max_speed * speed_margin)``
seconds, never locked out; in the meantime its agent sees no fresh odometry and stops, which is
the safe thing to do.

One track at a time: the gate believes the first pose it admits and judges the next ones
against the last it admitted. Isolated wrong poses (a marker confused for a frame, a glitch,
absurd values) are refused; a second source that publishes a consistent track of its own from
the first message on would be believed instead of the real one. Keeping such a source off the
bus is the access control's job (the secure profile), not this gate's.
"""

from __future__ import annotations

from collections import Counter
from enum import Enum

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hsi.messages import Odom
from hsi.swarm.rows import MANY, ONE, Rows, per_entry


class Reason(str, Enum):
    OUTSIDE = "outside"
    FUTURE = "future"
    OLD = "old"
    REPLAY = "replay"
    JUMP = "jump"


class Limits(BaseModel):
    """What a robot's odometry may say. Derive it from a world with `from_world`."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    arena: tuple[float, float, float, float] | None = Field(description="m, (x_min, x_max, y_min, y_max) of the arena; None: not checked")
    arena_margin: float = Field(0.5, ge=0, description="m, how far outside the arena a pose may lie (tracker noise, a robot against a wall)")
    max_speed: float = Field(gt=0, description="m/s, the robot's top speed (its actuator limit)")
    speed_margin: float = Field(2.0, ge=1, description="factor on max_speed allowed between two poses")
    jump_slack: float = Field(0.05, ge=0, description="m, position noise allowed on top of the speed bound")
    max_ahead_s: float = Field(0.5, ge=0, description="s, how far a stamp may lie ahead of the receiver's clock (clock skew)")
    max_age_s: float = Field(5.0, gt=0, description="s, how far a stamp may lie behind the receiver's clock (network delay)")

    @classmethod
    def from_world(cls, world, **overrides: float) -> "Limits":
        """The limits of a `hsi.config.WorldConfig`: its arena and its robot's ``max_v``."""
        fields = {"arena": (0.0, world.length, 0.0, world.width), "max_speed": world.robot.max_v}
        return cls(**(fields | overrides))


REASONS = tuple(Reason)
"""The reasons by code: the order of the table above, in which they are checked."""
OUTSIDE, FUTURE, OLD, REPLAY, JUMP = range(len(REASONS))


class GateRows:
    """The gate of robots ``0..n-1``, one row each (`hsi.swarm.rows`: arrays for N robots, numbers
    for one): the last admitted pose of each and its refusals by reason. The poses judged are row
    values too, with ``fresh`` saying which rows hold one."""

    def __init__(self, limits: Limits, n: int, xp: Rows = MANY) -> None:
        self.limits, self.xp = limits, xp
        self.has_last = xp.full(n, False, bool)
        self.last_x, self.last_y, self.last_stamp = xp.full(n, 0.0), xp.full(n, 0.0), xp.full(n, 0.0)
        self.refused = [xp.full(n, 0, np.int64) for _ in REASONS]  # per reason (REASONS order), per robot
        self.total_refused = xp.full(n, 0, np.int64)  # per robot, all reasons
        self._speed = limits.max_speed * limits.speed_margin
        m = limits.arena_margin  # the arena with its margin
        self._arena = None if limits.arena is None else (limits.arena[0] - m, limits.arena[1] + m, limits.arena[2] - m, limits.arena[3] + m)

    def _refusals(self, x, y, stamp, now: float) -> list:
        """Per reason of the table (in `REASONS` order), which rows it refuses."""
        lim, xp, has = self.limits, self.xp, self.has_last
        dt = stamp - self.last_stamp
        bound = self._speed * dt + lim.jump_slack
        if self._arena is None:
            outside = has & False
        else:
            x0, x1, y0, y1 = self._arena
            outside = xp.not_((x0 <= x) & (x <= x1) & (y0 <= y) & (y <= y1))
        return [outside, stamp > now + lim.max_ahead_s, stamp < now - lim.max_age_s, has & (dt <= 0),
                has & (xp.hypot(x - self.last_x, y - self.last_y, bound) > bound)]

    def _first(self, refusals: list) -> list:
        """Per reason, the rows it is the first reason to refuse (each refused row has one)."""
        first, seen = [], refusals[0] & False
        for r in refusals:
            first.append(r & self.xp.not_(seen))
            seen = seen | r
        return first

    def check(self, x, y, stamp, now: float):
        """Per row, the code (index in `REASONS`) of why its pose is implausible at the receiver's
        time ``now``, or -1 if it is plausible."""
        code = -1
        for k, first in enumerate(self._first(self._refusals(x, y, stamp, now))):
            code = self.xp.where(first, k, code)
        return code

    def admit(self, fresh, x, y, stamp, now: float):
        """Which of the ``fresh`` rows hold a plausible pose: each is remembered as its robot's
        latest; the others are counted, by reason."""
        xp = self.xp
        refusals = self._refusals(x, y, stamp, now)
        bad = fresh & (refusals[0] | refusals[1] | refusals[2] | refusals[3] | refusals[4])
        if xp.any(bad):  # (rare)
            for k, first in enumerate(self._first(refusals)):
                self.refused[k] = self.refused[k] + (bad & first)
            self.total_refused = self.total_refused + bad
        ok = fresh & xp.not_(bad)
        self.has_last = self.has_last | ok
        self.last_x, self.last_y, self.last_stamp = xp.where(ok, x, self.last_x), xp.where(ok, y, self.last_y), xp.where(ok, stamp, self.last_stamp)
        return ok

    def admit_batch(self, rows: np.ndarray, x: np.ndarray, y: np.ndarray, stamp: np.ndarray, now: float) -> np.ndarray:
        """`admit` for the entries of a batch (rows of `MANY`; a row may repeat: its entries are
        judged in order, `hsi.swarm.rows.per_entry`): per entry, whether it was admitted."""
        (ok,) = per_entry(len(self.has_last), rows, (x, y, stamp), lambda fresh, x, y, s: (self.admit(fresh, x, y, s, now),))
        return ok

    def refused_of(self, row: int) -> Counter[Reason]:
        """One robot's refusals by reason."""
        counts = (int(self.xp.get(c, row)) for c in self.refused)
        return Counter({r: c for r, c in zip(REASONS, counts) if c})


class PlausibilityGate:
    """One robot's odometry, as one receiver judges it, one `Odom` at a time: a `GateRows` of
    one row (the same rules, written once)."""

    def __init__(self, limits: Limits) -> None:
        self.rows = GateRows(limits, 1, ONE)
        self.last: Odom | None = None

    @property
    def limits(self) -> Limits:
        return self.rows.limits

    @property
    def refused(self) -> Counter[Reason]:
        return self.rows.refused_of(0)

    @property
    def total_refused(self) -> int:
        return self.rows.total_refused

    def check(self, odom: Odom, now: float) -> Reason | None:
        """Why ``odom`` is implausible at the receiver's time ``now``; None if it is plausible."""
        code = self.rows.check(odom.x, odom.y, odom.stamp, now)
        return None if code < 0 else REASONS[code]

    def admit(self, odom: Odom, now: float) -> bool:
        """True (and remembered as the latest pose) when ``odom`` is plausible; else counted."""
        ok = self.rows.admit(True, odom.x, odom.y, odom.stamp, now)
        if ok:
            self.last = odom
        return ok
