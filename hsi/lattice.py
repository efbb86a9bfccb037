"""The lattice of a formation: each robot's place in it from its id, the swarm's size and the shape alone.

Robots fill the formation row by row, front row first: robot ``i`` of ``N`` with ``c`` columns
sits in row ``i // c`` and column ``i % c``. Its *lateral rank* is its signed place across the
direction of travel, in units of the lateral spacing ``s``; its *row* counts rows from the front.

| shape  | columns ``c``               | lateral rank of (row, column)                        | row pitch   |
|--------|-----------------------------|------------------------------------------------------|-------------|
| line   | N (one row)                 | ``column - (N - 1) / 2``                             | -           |
| grid   | ``columns``, else ceil(√N)  | ``column - (c - 1) / 2`` (+ shift of a short row)    | row_spacing |
| hex    | ``columns``, else ceil(√N)  | as grid, ``+ 1/2`` in odd rows                        | row_spacing |
| wedge  | 1, then 2 in every row      | robot 0 at the tip, ``0``; robot ``i`` in row ``k = (i + 1) // 2``: ``-k/2`` (odd ``i``), ``+k/2`` (even) | row_spacing |

The wedge is a V pointing ahead, on the hex lattice: at its row pitch ``s * sqrt(3) / 2``
(`pitch`) every robot is ``s`` from its neighbours on its arm, each arm 30 degrees off the
direction of travel.

A short last row (``k < c`` robots) is shifted by ``floor((c - k) / 2)`` lattice places, so it
stays on the lattice and near the centre line. Cohesion (`hsi.swarm.cohesion`) changes ``s``, so
every row contracts or spreads around the centre line at once: one step moves the outermost
robot by ``max|rank| * y_offset``, which is ``(N - 1) / 2 * y_offset`` for the line (the paper's
three robots: the outer two by ``y_offset``, the middle one not at all) and about
``sqrt(N) / 2 * y_offset`` for a square block.

The rows keep a fixed distance ``row_spacing`` along the direction of travel: robots drive at one
speed, so a gap between rows could only change by some rows waiting or reversing; a row never
drives through the row ahead of it. Each robot's goal is the goal line pushed ahead by its
distance from the back row, so the block arrives in formation with every robot across the line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal, get_args

Shape = Literal["line", "grid", "hex", "wedge"]
SHAPES: tuple[str, ...] = get_args(Shape)
"""The shapes, by code (the decision core holds a row's shape as its index here)."""


@dataclass(frozen=True)
class Place:
    """Where one robot belongs in the formation."""

    rank: float  # lateral rank: y = centre_y + rank * spacing
    row: int  # 0 = the front row
    rows: int  # rows in the formation

    @property
    def rows_ahead_of_back(self) -> int:
        return self.rows - 1 - self.row


def pitch(shape: Shape, spacing: float) -> float:
    """m between two rows of a formation ``spacing`` apart, by default: ``spacing`` (grid),
    ``spacing * sqrt(3) / 2`` (hex, wedge: the hex lattice), 0 (a line has one row)."""
    if shape == "line":
        return 0.0
    return spacing * math.sqrt(3) / 2 if shape in ("hex", "wedge") else spacing


def columns(n: int, shape: Shape, requested: int | None = None) -> int:
    """Robots per row: all of them for a line; ``requested`` or ceil(sqrt(n)) for a block; two
    for a wedge (its widest row)."""
    if shape == "line":
        return n
    if shape == "wedge":
        return min(n, 2)
    return max(1, min(n, requested if requested is not None else math.isqrt(n - 1) + 1))


def place(i: int, n: int, shape: Shape = "line", requested_columns: int | None = None) -> Place:
    """Robot ``i``'s place in a formation of ``n`` robots (``0 <= i < n``)."""
    if not 0 <= i < n:
        raise ValueError(f"robot {i} is not in a swarm of {n}")
    if shape == "wedge":
        k = (i + 1) // 2
        return Place(rank=0.0 if i == 0 else (-k / 2 if i % 2 else k / 2), row=k, rows=n // 2 + 1)
    c = columns(n, shape, requested_columns)
    rows = -(-n // c)
    row, column = divmod(i, c)
    rank = column - (c - 1) / 2
    in_row = min(c, n - row * c)
    if in_row < c:
        rank += (c - in_row) // 2  # a short last row: on the lattice, near the centre
    if shape == "hex" and row % 2 == 1:
        rank += 0.5
    return Place(rank=rank, row=row, rows=rows)


@lru_cache(maxsize=256)  # every agent's parameters ask for it (the spacing bound); a thousand agents, one answer
def reach(n: int, shape: Shape = "line", requested_columns: int | None = None) -> float:
    """The largest ``|rank|`` in the formation: the outermost robot is ``reach * s`` from the centre line."""
    if shape == "wedge":
        return (n // 2) / 2
    return max(abs(place(i, n, shape, requested_columns).rank) for i in _extremes(n, shape, requested_columns))


def _extremes(n: int, shape: Shape, requested_columns: int | None) -> list[int]:
    """Robots that can hold the largest |rank|: both ends of the first two rows and of the last."""
    c = columns(n, shape, requested_columns)
    ends = {0, min(c, n) - 1, n - 1, n - (n - 1) % c - 1}
    if n > c:
        ends |= {c, min(2 * c, n) - 1}
    return sorted(ends)


def depth_rows(n: int, shape: Shape = "line", requested_columns: int | None = None) -> int:
    """Row gaps between the front row and the back row."""
    if shape == "wedge":
        return n // 2
    c = columns(n, shape, requested_columns)
    return -(-n // c) - 1
