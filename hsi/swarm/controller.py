"""The paper's heading controller for a unicycle: constant forward speed, proportional turn.

``e = atan2(sin(phi - theta), cos(phi - theta))`` with ``phi`` the bearing to the target,
``omega = Kp * e``, both outputs saturated to the robot's actuator limits.
A controller is a pure function ``(pose, target) -> (v, omega)``, built by a factory.
"""

from __future__ import annotations

import math
from typing import Callable

from hsi.geometry import wrap

Pose = tuple[float, float, float]  # x (m), y (m), theta (rad)
Controller = Callable[[Pose, tuple[float, float]], tuple[float, float]]


def clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def unicycle(v0: float, kp: float, max_v: float, max_omega: float, slow_turns: bool = False) -> Controller:
    """The paper's controller with speed ``v0`` (m/s) and heading gain ``kp`` (1/s).

    With ``slow_turns`` the forward speed is ``v0 * max(cos e, 0)``: the robot turns on the spot
    towards a waypoint behind or beside it instead of sweeping an arc past it. Small lateral
    moves (cohesion steps in a large swarm) then land where they should, without overshoot.
    """
    v = clip(v0, max_v)

    def control(pose: Pose, target: tuple[float, float]) -> tuple[float, float]:
        x, y, theta = pose
        error = wrap(math.atan2(target[1] - y, target[0] - x) - theta)
        speed = v * max(math.cos(error), 0.0) if slow_turns else v
        return speed, clip(kp * error, max_omega)

    return control
