"""Waypoints from a robot's position to the goal line (paper, Section III).

``x_offset = |x_i - x_d| / M`` and ``W = {(x_i + k * x_offset, y_n) : k = 0..M}``: the first
waypoint moves the robot sideways to its new lateral place ``y_n``, the rest lead straight to
the goal line ``x_d``. A path is therefore three numbers, ``(x_i, x_offset, y_n)``, and
waypoint ``k`` is `point` of them: the decisions (`hsi.swarm.core`) hold one path per robot as
row values. On another direction of travel (`hsi.swarm.behaviours`) the same waypoints are
turned with the frame, and y has its step too: ``(y_i, y_offset)``. Every function takes row values (`hsi.swarm.rows`: arrays of N robots, or one
robot's numbers).
"""

from __future__ import annotations

from hsi.swarm.rows import MANY, Rows

Point = tuple[float, float]


def step(x_i, x_d, m: int):
    """``x_offset``: signed, so a goal behind the robot works too."""
    return (x_d - x_i) / m


def point(x_i, x_offset, k):
    """x of waypoint ``k`` (its y is the path's ``y_n``)."""
    return x_i + k * x_offset


def waypoints(x_i: float, y_n: float, x_d: float, m: int) -> list[Point]:
    """The whole path, as points."""
    x_offset = step(x_i, x_d, m)
    return [(point(x_i, x_offset, k), y_n) for k in range(m + 1)]


def advance(index, x, y, x_i, x_offset, y_n, m: int, accept_radius: float, moving, xp: Rows = MANY, *, y_offset=0.0):
    """The index of the waypoint to track, per robot of ``moving`` (the others keep theirs):
    skips every waypoint already within ``accept_radius`` of ``(x, y)``. It is ``m + 1`` once the
    last one is reached. Waypoint ``k`` is ``(point(x_i, x_offset, k), point(y_n, y_offset, k))``:
    ``y_offset`` is 0 on the paper's direction of travel, not on another (`hsi.swarm.behaviours`)."""
    pending = moving & (index <= m)
    while True:
        near = pending & (xp.hypot(point(x_i, x_offset, index) - x, point(y_n, y_offset, index) - y, accept_radius) <= accept_radius)
        if not xp.any(near):
            return index
        index = index + near
        pending = near & (index <= m)
