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

from hsi.geometry import hypot_exact
from hsi.messages import Odom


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
    """The gate of robots ``0..n-1``, one row each: the last admitted pose of each and its
    refusals by reason. Entries are given as arrays, one per pose judged: ``rows`` (which robot;
    no robot twice in one call) and its ``x``, ``y`` and ``stamp``."""

    def __init__(self, limits: Limits, n: int) -> None:
        self.limits = limits
        self.has_last = np.zeros(n, dtype=bool)
        self.last_x, self.last_y, self.last_stamp = np.zeros(n), np.zeros(n), np.zeros(n)
        self.refused = np.zeros((n, len(REASONS)), dtype=np.int64)  # per robot, per reason (REASONS order)
        self.total_refused = np.zeros(n, dtype=np.int64)  # per robot, all reasons
        self._speed = limits.max_speed * limits.speed_margin

    def _refusals(self, rows: np.ndarray, x: np.ndarray, y: np.ndarray, stamp: np.ndarray, now: float) -> list[np.ndarray]:
        """Per reason of the table (in `REASONS` order), the mask of the entries it refuses."""
        lim = self.limits
        has = self.has_last[rows]
        dt = stamp - self.last_stamp[rows]
        bound = self._speed * dt + lim.jump_slack
        masks = [np.zeros(len(rows), dtype=bool)]
        if lim.arena is not None:
            x0, x1, y0, y1 = lim.arena
            m = lim.arena_margin
            masks[0] = ~((x0 - m <= x) & (x <= x1 + m) & (y0 - m <= y) & (y <= y1 + m))
        return [*masks, stamp > now + lim.max_ahead_s, stamp < now - lim.max_age_s, has & (dt <= 0),
                has & (hypot_exact(x - self.last_x[rows], y - self.last_y[rows], bound) > bound)]

    @staticmethod
    def _first(masks: list[np.ndarray]) -> np.ndarray:
        """Per entry, the code of the first reason that refuses it, or -1."""
        why = np.full(len(masks[0]), -1, dtype=np.int64)
        for code in range(len(masks) - 1, -1, -1):  # from the table's last line up: an earlier reason wins
            why[masks[code]] = code
        return why

    def check(self, rows: np.ndarray, x: np.ndarray, y: np.ndarray, stamp: np.ndarray, now: float) -> np.ndarray:
        """Per entry, the code (index in `REASONS`) of why it is implausible at the receiver's
        time ``now``, or -1 if it is plausible."""
        return self._first(self._refusals(rows, x, y, stamp, now))

    def admit(self, rows: np.ndarray, x: np.ndarray, y: np.ndarray, stamp: np.ndarray, now: float) -> np.ndarray:
        """A mask of the plausible entries, each remembered as its robot's latest pose; the
        others counted, by reason."""
        masks = self._refusals(rows, x, y, stamp, now)
        ok = ~(masks[0] | masks[1] | masks[2] | masks[3] | masks[4])
        if len(ok) != np.count_nonzero(ok):  # (rare: refusals to count, only some entries to remember)
            bad = ~ok
            self.refused[rows[bad], self._first(masks)[bad]] += 1
            self.total_refused[rows[bad]] += 1
            rows, x, y, stamp = rows[ok], x[ok], y[ok], stamp[ok]
        self.has_last[rows] = True
        self.last_x[rows], self.last_y[rows], self.last_stamp[rows] = x, y, stamp
        return ok

    def refused_of(self, row: int) -> Counter[Reason]:
        """One robot's refusals by reason."""
        return Counter({r: int(c) for r, c in zip(REASONS, self.refused[row]) if c})


ONE = np.zeros(1, dtype=np.int64)  # the rows of a gate of one robot


class PlausibilityGate:
    """One robot's odometry, as one receiver judges it, one `Odom` at a time: a `GateRows` of
    one row (the same rules, written once)."""

    def __init__(self, limits: Limits) -> None:
        self.rows = GateRows(limits, 1)
        self.last: Odom | None = None

    @property
    def limits(self) -> Limits:
        return self.rows.limits

    @property
    def refused(self) -> Counter[Reason]:
        return self.rows.refused_of(0)

    @property
    def total_refused(self) -> int:
        return int(self.rows.total_refused[0])

    @staticmethod
    def _entry(odom: Odom) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array([odom.x]), np.array([odom.y]), np.array([odom.stamp])

    def check(self, odom: Odom, now: float) -> Reason | None:
        """Why ``odom`` is implausible at the receiver's time ``now``; None if it is plausible."""
        code = int(self.rows.check(ONE, *self._entry(odom), now)[0])
        return None if code < 0 else REASONS[code]

    def admit(self, odom: Odom, now: float) -> bool:
        """True (and remembered as the latest pose) when ``odom`` is plausible; else counted."""
        ok = bool(self.rows.admit(ONE, *self._entry(odom), now)[0])
        if ok:
            self.last = odom
        return ok
