"""Plane geometry shared by the robots' controllers and the overhead tracker."""

from __future__ import annotations

import math


def wrap(angle: float) -> float:
    """An angle in radians, wrapped to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))
