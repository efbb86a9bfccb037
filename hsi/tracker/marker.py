"""How a fiducial marker sits on a robot: the one definition shared by the renderer and the detector.

A marker of side ``s`` metres (the outer edge of its black border) lies flat, centred on the
robot, with the *top* edge of the marker image towards the robot's front::

        robot heading (theta) -->

        BL ---------- TL          seen from above, theta = 0:
        |   marker     |  front     TL = (x + s/2, y + s/2)   TR = (x + s/2, y - s/2)
        BR ---------- TR            BR = (x - s/2, y - s/2)   BL = (x - s/2, y + s/2)

Corners are listed in ArUco's order (the marker image's top-left, top-right, bottom-right,
bottom-left), which the detector returns whatever the marker's rotation in the picture: that
is what makes the heading observable. Floor frame: metres, x along the arena, y to its left,
theta counter-clockwise from +x.
"""

from __future__ import annotations

import math

import numpy as np


def marker_corners(x: float, y: float, theta: float, side: float) -> np.ndarray:
    """``(4, 2)`` floor coordinates (m) of a marker's corners, in ArUco order (TL, TR, BR, BL)."""
    f = np.array([math.cos(theta), math.sin(theta)])  # robot forward = marker image "up"
    r = np.array([f[1], -f[0]])  # robot right = marker image "right"
    h = side / 2
    c = np.array([x, y])
    return np.stack([c + h * (f - r), c + h * (f + r), c + h * (-f + r), c + h * (-f - r)])


def pose_from_corners(corners: np.ndarray) -> tuple[float, float, float, float]:
    """Inverse of `marker_corners` for four measured floor corners (TL, TR, BR, BL).

    Returns ``(x m, y m, theta rad, side m)``. The centre is the mean of the corners (they form a
    square once mapped to the floor); the heading averages the two "up" edges and the two
    "right" edges turned by +90 degrees, so noise on any one corner is shared out.
    """
    tl, tr, br, bl = np.asarray(corners, dtype=float).reshape(4, 2)
    up = (tl - bl) + (tr - br)
    right = (tr - tl) + (br - bl)
    forward = up + np.array([-right[1], right[0]])  # right turned +90 deg points forward too
    x, y = (tl + tr + br + bl) / 4
    side = (np.linalg.norm(up) + np.linalg.norm(right)) / 4
    return float(x), float(y), math.atan2(forward[1], forward[0]), float(side)

