"""A plausibility gate for one robot's odometry: refuse what the robot cannot have done.

Access control stops a rogue publisher, not a glitching source: an overhead tracker that
confuses two markers makes a robot jump across the arena, a clock that is off stamps a pose in
the future. Each consumer of a robot's odometry (its agent, the operator's progress trigger)
keeps one `PlausibilityGate` per robot; `check` says why a pose is refused, `admit` also counts
the refusal or remembers the pose. Pure: no I/O, no clock of its own (the receiver passes its
``now``, in the same time base as the stamps).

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

import math
from collections import Counter
from enum import Enum

from pydantic import BaseModel, ConfigDict, Field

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


class PlausibilityGate:
    """One robot's odometry, as one receiver judges it; counts what it refuses, by reason."""

    def __init__(self, limits: Limits) -> None:
        self.limits = limits
        self.last: Odom | None = None
        self.refused: Counter[Reason] = Counter()

    @property
    def total_refused(self) -> int:
        return sum(self.refused.values())

    def check(self, odom: Odom, now: float) -> Reason | None:
        """Why ``odom`` is implausible at the receiver's time ``now``; None if it is plausible."""
        lim = self.limits
        if lim.arena is not None:
            x0, x1, y0, y1 = lim.arena
            m = lim.arena_margin
            if not (x0 - m <= odom.x <= x1 + m and y0 - m <= odom.y <= y1 + m):
                return Reason.OUTSIDE
        if odom.stamp > now + lim.max_ahead_s:
            return Reason.FUTURE
        if odom.stamp < now - lim.max_age_s:
            return Reason.OLD
        p = self.last
        if p is None:
            return None
        dt = odom.stamp - p.stamp
        if dt <= 0:
            return Reason.REPLAY
        if math.hypot(odom.x - p.x, odom.y - p.y) > lim.max_speed * lim.speed_margin * dt + lim.jump_slack:
            return Reason.JUMP
        return None

    def admit(self, odom: Odom, now: float) -> bool:
        """True (and remembered as the latest pose) when ``odom`` is plausible; else counted."""
        reason = self.check(odom, now)
        if reason is not None:
            self.refused[reason] += 1
            return False
        self.last = odom
        return True

