"""Neighbours on a uniform grid: every pair of points within a reach, without all pairs (numpy).

Used by the scanner's numpy path (`hsi.world.lidar`: who is near enough to be seen) and the
world's clearance (`hsi.world.sim`: the pairs that can be the nearest)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Cells(NamedTuple):
    """Points on a grid of square cells ``size`` wide from ``(x_min, y_min)``, numbered column by
    column (``height`` cells a column, with room for the neighbours at -1 and +1): each point's
    cell ``key``, and the points in the order of their cells (``order``, ``by_cell`` their keys)."""

    key: np.ndarray
    order: np.ndarray
    by_cell: np.ndarray
    height: int
    x_min: float
    y_min: float


def cells(x: np.ndarray, y: np.ndarray, size: float) -> Cells:
    """The grid of ``size`` cells of the points ``(x, y)``."""
    x_min, y_min = float(x.min()), float(y.min())
    cx, cy = np.floor((x - x_min) / size).astype(np.intp), np.floor((y - y_min) / size).astype(np.intp)
    height = int(cy.max()) + 3
    key = cx * height + cy + 1
    order = np.argsort(key, kind="stable")
    return Cells(key, order, key.take(order), height, x_min, y_min)


def neighbours(x: np.ndarray, y: np.ndarray, robots: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """``(row in robots, other robot)`` for every robot within ``reach`` of a scanning one (not
    itself), from a grid of ``reach`` cells (`cells`): a neighbour lies in the scanner's cell or
    one of the eight around it, and each column's three cells are one run of the robots sorted
    by cell."""
    key, order, by_cell, height, _, _ = cells(x, y, reach)
    mine = key.take(robots)
    column = (mine[:, None] + np.array([-height, 0, height])).ravel()  # (S * 3,): the columns left, here, right
    first = np.searchsorted(by_cell, column - 1, "left")
    owner, at = runs(first, np.searchsorted(by_cell, column + 1, "right") - first)
    a, j = owner // 3, order.take(at)
    i = robots.take(a)
    dx, dy = x.take(j) - x.take(i), y.take(j) - y.take(i)
    near = np.flatnonzero((dx * dx + dy * dy <= reach * reach) & (j != i))
    return a.take(near), j.take(near)


def runs(start: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(owner, value)`` of the runs ``start[w], start[w] + 1, ..., start[w] + length[w] - 1``
    laid end to end (``owner = w``; a length of 0 or less is an empty run): one cumulative sum of
    steps of 1 that jump at each run's first value."""
    keep = np.flatnonzero(length > 0)
    start, length = start.take(keep), length.take(keep)
    if not len(keep):
        return keep, keep.copy()
    ends = np.cumsum(length)
    step = np.ones(int(ends[-1]), dtype=np.intp)
    step[0] = start[0]
    step[ends[:-1]] = start[1:] - start[:-1] - length[:-1] + 1
    return np.repeat(keep, length), np.cumsum(step)
