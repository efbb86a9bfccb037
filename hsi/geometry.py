"""Plane geometry shared by the robots' decisions (`hsi.swarm.core`) and the overhead tracker."""

from __future__ import annotations

import math

import numpy as np


def wrap(angle, xp=math):
    """An angle in radians, wrapped to (-pi, pi]. ``xp``: what computes it, ``math`` for a
    number (the default) or a `hsi.swarm.rows` namespace for row values."""
    return xp.atan2(xp.sin(angle), xp.cos(angle))


def hypot_exact(dx: np.ndarray, dy: np.ndarray, near) -> np.ndarray:
    """``math.hypot`` elementwise, fast: numpy's ``hypot`` (which may differ from Python's by an
    ulp), redone with ``math.hypot`` wherever it lies within 1e-9 of ``near`` (an array or a
    scalar), the only place where an ulp can change a comparison with it. So a distance compared
    with a bound decides as ``math.hypot`` would, on any numpy."""
    d = np.hypot(dx, dy)
    close = np.abs(d - near) <= 1e-9
    if np.count_nonzero(close):  # (rare; and where dx or dy is 0 both give the other's magnitude, exactly)
        close &= (dx != 0) & (dy != 0)
    if np.count_nonzero(close):
        for k in np.flatnonzero(close).tolist():
            d[k] = math.hypot(float(dx[k]), float(dy[k]))
    return d
