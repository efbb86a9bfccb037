"""The geometry the models share: ordered intervals, rows ahead of the back row, the widest spacing
an arena leaves a line of robots."""

from __future__ import annotations

from hsi import lattice


def interval(v: tuple[float, float], axis: str) -> tuple[float, float]:
    if not v[0] < v[1]:
        raise ValueError(f"{axis} = [{v[0]}, {v[1]}] must have {axis}_low < {axis}_high")
    return v



def ahead_of_back(x: float, place: lattice.Place, row_spacing: float) -> float:
    """``x`` moved ahead by the place's distance from the back row (exactly ``x`` for one row)."""
    ahead = place.rows_ahead_of_back
    return x + ahead * row_spacing if ahead else x


def max_spacing(count: int, centre_y: float, width: float, inset: float) -> float:
    """The widest spacing of a line of ``count`` robots centred at ``centre_y`` that keeps every
    robot at least ``inset`` (m) inside an arena ``width`` (m) wide. (A formation of several rows
    passes the count of lattice places across it, ``2 * reach + 1``.)"""
    if count < 2:
        return float("inf")
    room = min(centre_y - inset, width - inset - centre_y)
    return max(0.0, 2.0 * room / (count - 1))
