"""The paper's heading controller for a unicycle: constant forward speed, proportional turn.

``e = atan2(sin(phi - theta), cos(phi - theta))`` with ``phi`` the bearing to the target,
``omega = Kp * e``, both outputs saturated to the robot's actuator limits.
A controller is a pure function ``(pose, target[, forward]) -> (v, omega)``, built by a factory; its
numbers are row values (`hsi.swarm.rows`: arrays of N robots, or one robot's numbers).
"""

from __future__ import annotations

from typing import Callable

from hsi.geometry import wrap
from hsi.swarm.rows import MANY, Rows

Pose = tuple  # x (m), y (m), theta (rad)
Controller = Callable[[Pose, tuple], tuple]


def clip(value, limit: float, xp: Rows = MANY):
    return xp.maximum(-limit, xp.minimum(limit, value))


def unicycle(v0: float, kp: float, max_v: float, max_omega: float, slow_turns: bool = False, xp: Rows = MANY) -> Controller:
    """The paper's controller with speed ``v0`` (m/s) and heading gain ``kp`` (1/s).

    With ``slow_turns`` the forward speed is ``v0 * max(cos e, 0)``: the robot turns on the spot
    towards a waypoint behind or beside it instead of sweeping an arc past it. Small lateral
    moves (cohesion steps in a large swarm) then land where they should, without overshoot.
    """
    v = max(-max_v, min(max_v, v0))

    def control(pose: Pose, target: tuple, forward=None) -> tuple:
        """``forward``: the speed instead of ``v0``, per row (within the limits), or None."""
        x, y, theta = pose
        error = wrap(xp.atan2(target[1] - y, target[0] - x) - theta, xp)
        speed = v if forward is None else forward
        speed = speed * xp.maximum(xp.cos(error), 0.0) if slow_turns else speed
        return speed, clip(kp * error, max_omega, xp)

    return control
