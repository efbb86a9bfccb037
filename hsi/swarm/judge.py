"""The safety filter's point-level loops for N robots, compiled (numba): the kernel's crowds.

`hsi.swarm.safety.SafetyRows.guard` keeps each looked-at row's obstacle points from its scan and
judges the points that might bound its command. In a dense formation that is every row and a
few hundred points each, every tick; these do point by point what `points_of_rows` and
`speed_bounds_of_rows` do for all points at once, with the same arithmetic in the same order
(numpy's ``cos``, ``sin`` and ``hypot`` are the C library's here, as the world's physics already
requires: ``tests/world/test_sim.py``), so the points and the interval ``[v_lo, v_hi]`` are the
same bit for bit (``tests/swarm/test_safety.py`` against the numpy functions, on hypothesis
inputs). `hsi.swarm.safety.SafetyRows` turns to them as the lidar does to its compiled scan,
once they pay for loading numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def keep_points(hit_row: np.ndarray, hit_beam: np.ndarray, hit_rho: np.ndarray, dirty: np.ndarray, x: np.ndarray,
                y: np.ndarray, theta: np.ndarray, bearings: np.ndarray, range_min: float, reach: np.ndarray, limit: np.ndarray,
                near_x: np.ndarray, near_y: np.ndarray, radius: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """`points_of_rows` of the hits of the ``dirty`` rows (``hit_row`` ascending), each point's
    distance from its row's ``(near_x, near_y)`` and each row's nearest (inf: none): ``(row, px,
    py, d, near)``. ``limit``: each row's ``radius + hypot(near_x - x, near_y - y)``, from numpy."""
    count = 0
    for h in range(len(hit_row)):
        count += dirty[hit_row[h]]
    row_out, px_out = np.empty(count, np.int64), np.empty(count, np.float64)
    py_out, d_out = np.empty(count, np.float64), np.empty(count, np.float64)
    near = np.full(len(dirty), np.inf)
    k = 0
    for h in range(len(hit_row)):
        r = hit_row[h]
        if not dirty[r]:
            continue
        rho = np.float64(hit_rho[h])
        if not (rho >= range_min and rho <= reach[r] and rho < limit[r]):
            continue
        angle = theta[r] + bearings[hit_beam[h]]
        px, py = x[r] + rho * np.cos(angle), y[r] + rho * np.sin(angle)
        d = np.hypot(px - near_x[r], py - near_y[r])
        if d < radius[r]:
            row_out[k], px_out[k], py_out[k], d_out[k] = r, px, py, d
            near[r] = min(near[r], d)
            k += 1
    return row_out[:k], px_out[:k], py_out[:k], d_out[:k], near


@njit(cache=True, error_model="numpy")
def bounds(row: np.ndarray, px: np.ndarray, py: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray, margin: float,
           gamma: np.ndarray, turn: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """`speed_bounds_of_rows`: ``(v_lo, v_hi)`` of ``n`` rows from the points, each with its row
    (``turn``: each row's)."""
    every = np.ones(n, dtype=np.bool_)
    return bounds_within(row, px, py, np.zeros(len(row)), every, np.full(n, np.inf), x, y, theta, margin, gamma, turn, n)


@njit(cache=True, error_model="numpy")
def bounds_within(row: np.ndarray, px: np.ndarray, py: np.ndarray, d: np.ndarray, judge: np.ndarray, far: np.ndarray,
                  x: np.ndarray, y: np.ndarray, theta: np.ndarray, margin: float, gamma: np.ndarray, turn: np.ndarray,
                  n: int) -> tuple[np.ndarray, np.ndarray]:
    """`bounds` of the points of the rows of ``judge`` whose distance ``d`` is within their row's
    ``far`` (the guard's selection, without making it)."""
    v_lo, v_hi = np.full(n, -np.inf), np.full(n, np.inf)
    for p in range(len(row)):
        r = row[p]
        if not (judge[r] and d[p] <= far[r]):
            continue
        th, t = theta[r], turn[r]
        c, s, ct, st = np.cos(th), np.sin(th), np.cos(t), np.sin(t)
        dx, dy = px[p] - x[r], py[p] - y[r]
        rho = np.hypot(dx, dy)
        along, across = (dx * c + dy * s) / rho, (dy * c - dx * s) / rho  # cos(phi), sin(phi)
        along2, across2 = along * ct + across * st, across * ct - along * st  # at the arc's other end
        passes = (_sign(across) != _sign(across2)) or (across == 0.0)
        ahead = 1.0 if passes and (along + along2 > 0.0) else _maximum(along, along2)
        behind = -1.0 if passes and (along + along2 < 0.0) else _minimum(along, along2)
        room = (gamma[r] * 0.5) * _maximum(rho - margin, 0.0)
        hi = room / ahead if ahead > 0.0 else np.inf
        lo = room / behind if behind < 0.0 else -np.inf
        v_hi[r] = _minimum(v_hi[r], hi)
        v_lo[r] = _maximum(v_lo[r], lo)
    return v_lo, v_hi


@njit(cache=True)
def _sign(a: float) -> float:
    """``np.sign``: -1, 0 or 1, NaN for NaN."""
    if a != a:
        return a
    return 1.0 if a > 0.0 else -1.0 if a < 0.0 else 0.0


@njit(cache=True)
def _maximum(a: float, b: float) -> float:
    """``np.maximum``: NaN if either is."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@njit(cache=True)
def _minimum(a: float, b: float) -> float:
    """``np.minimum``: NaN if either is."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b
