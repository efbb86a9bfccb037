"""The paper's heading controller for a unicycle: constant forward speed, proportional turn.

``e = atan2(sin(phi - theta), cos(phi - theta))`` with ``phi`` the bearing to the target,
``omega = Kp * e``, both outputs saturated to the robot's actuator limits.
A controller is a pure function ``(pose, target) -> (v, omega)``, built by a factory; its
numbers are floats or arrays (one entry per robot) alike.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from hsi.geometry import wrap

Pose = tuple  # x (m), y (m), theta (rad): floats or arrays
Controller = Callable[[Pose, tuple], tuple]


def clip(value, limit: float):
    return np.maximum(-limit, np.minimum(limit, value))


def unicycle(v0: float, kp: float, max_v: float, max_omega: float, slow_turns: bool = False) -> Controller:
    """The paper's controller with speed ``v0`` (m/s) and heading gain ``kp`` (1/s).

    With ``slow_turns`` the forward speed is ``v0 * max(cos e, 0)``: the robot turns on the spot
    towards a waypoint behind or beside it instead of sweeping an arc past it. Small lateral
    moves (cohesion steps in a large swarm) then land where they should, without overshoot.
    """
    v = float(clip(v0, max_v))

    def control(pose: Pose, target: tuple) -> tuple:
        x, y, theta = pose
        error = wrap(np.arctan2(target[1] - y, target[0] - x) - theta)
        speed = v * np.maximum(np.cos(error), 0.0) if slow_turns else v
        return speed, clip(kp * error, max_omega)

    return control
