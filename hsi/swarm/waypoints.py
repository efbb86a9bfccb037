"""Waypoints from a robot's position to the goal line (paper, Section III).

``x_offset = |x_i - x_d| / M`` and ``W = {(x_i + k * x_offset, y_n) : k = 0..M}``: the first
waypoint moves the robot sideways to its new lateral place ``y_n``, the rest lead straight to
the goal line ``x_d``.
"""

from __future__ import annotations

import math

Point = tuple[float, float]


def waypoints(x_i: float, y_n: float, x_d: float, m: int) -> list[Point]:
    x_offset = (x_d - x_i) / m  # signed, so a goal behind the robot works too
    return [(x_i + k * x_offset, y_n) for k in range(m + 1)]


def advance(index: int, x: float, y: float, path: list[Point], accept_radius: float) -> int:
    """The index of the waypoint to track: skips every waypoint already within ``accept_radius``.

    Returns ``len(path)`` once the last one is reached.
    """
    while index < len(path) and math.hypot(path[index][0] - x, path[index][1] - y) <= accept_radius:
        index += 1
    return index
