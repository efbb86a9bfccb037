"""Plane geometry shared by the robots' decisions (`hsi.swarm.core`) and the overhead tracker.

Every function takes floats or numpy arrays (one entry per robot) alike.
"""

from __future__ import annotations

import math

import numpy as np


def wrap(angle):
    """An angle in radians, wrapped to (-pi, pi]."""
    return np.arctan2(np.sin(angle), np.cos(angle))


def hypot_exact(dx: np.ndarray, dy: np.ndarray, near) -> np.ndarray:
    """``math.hypot`` elementwise, fast: numpy's ``hypot`` (which may differ from Python's by an
    ulp), redone with ``math.hypot`` wherever it lies within 1e-9 of ``near`` (an array or a
    scalar), the only place where an ulp can change a comparison with it. So a distance compared
    with a bound decides as ``math.hypot`` would, on any numpy."""
    d = np.hypot(dx, dy)
    for k in np.nonzero(np.abs(d - near) <= 1e-9)[0]:
        d[k] = math.hypot(float(dx[k]), float(dy[k]))
    return d
