"""The safety filter: between a robot's controller and its wheels, from its own laser scan alone.

Each robot keeps itself off walls and off the other robots, whatever its commands say, with no
positions of the others: only its own scan (`hsi.config.LidarConfig`), its own odometry and its
own commands. It changes the controller's ``(v, omega)`` as little as possible: ``omega`` never
(the robot is a disc turning about its centre: turning moves no part of it closer to anything),
``v`` to the nearest speed inside ``[v_lo, v_hi]``, the interval where a control barrier
function's condition holds for every obstacle point seen. That clip is the exact solution of the
filter's quadratic programme ``min (v - v_ref)^2 + (omega - omega_ref)^2`` under those
constraints.

The barrier. For an obstacle point ``o`` seen at range ``rho`` and bearing ``phi`` from the
heading, the robot's gap to it is ``g = rho - (r + d)`` (``r`` the robot's radius, ``d`` the
safe distance). Driving at ``v`` along the heading changes it at ``dg/dt = -v cos(phi)``.
The filter enforces, for every point,

    v cos(phi) <= (gamma / 2) * max(g, 0)

half the usual barrier rate, because another robot doing the same from its own scan takes the
other half: for two robots, the nearest point each sees of the other lies on the line between
their centres, so their two conditions add up to ``dG/dt >= -gamma G`` for the gap ``G`` between
them, and walls, which do not move, get the half-rate condition too (more cautious than needed).
Inside the margin (``g < 0``) no motion towards the point is allowed, and ``v = 0`` is always
allowed, so the constraints can always be met.

Latency. The scan is ``a_s`` s old when a command is decided, odometry ``a_o`` s, and the command
lands about ``a_o`` s later (the loop is symmetric, as `hsi.swarm.predict` assumes) and is held for
one control period ``T``: the barrier acts on a gap ``tau = a_s + 2 a_o + T`` s old. The delayed
condition ``dg/dt >= -gamma g(t - tau)`` keeps ``g`` positive when ``gamma tau <= 1/e`` (the linear
delay equation's solutions stay positive exactly then), so the filter uses
``gamma = min(gamma_max, 1 / (e tau))``. Obstacle points are kept in the world frame, from the
odometry pose nearest the scan's stamp, and re-expressed at the robot's latest (or predicted)
pose at every command: the robot's own motion since the scan is not a latency.

Range. Only points within ``reach`` m of where the scan was taken count. A point that comes
into reach is ``reach - r - d`` m away; in ``tau`` s two robots close at most ``2 v_max tau``, so
the guarantee needs ``tau < (reach - r - d) / (2 v_max)``. Beyond that latency the filter
stops the robot (``v = 0``), as it does when the scan is stale or missing.

Where the guarantee ends: obstacles the scanner cannot see (nearer than ``range_min``, the
LDS-01's blind zone, which the safe distance keeps the robot out of as long as nothing pushes
it; thinner than the gap between two beams), range noise beyond the safe distance, a robot that
does not run the filter (or is pushed), odometry that lies, and latency measured wrong (clocks
out of step). The filter is the same function for one robot (plain numbers, a scan as a 1-D
array) and for N (arrays, scans as ``(N, beams)``): see `hsi.swarm.rows`.
"""

from __future__ import annotations

import math

import numpy as np

from hsi.swarm.rows import MANY, Rows

INV_E = 1.0 / math.e


def points(ranges: np.ndarray, x, y, theta, bearings: np.ndarray, range_min: float, reach, near_x, near_y, radius,
           xp: Rows = MANY) -> tuple[np.ndarray, np.ndarray]:
    """The obstacle points of a scan taken at pose ``(x, y, theta)`` (row values), in the world
    frame, that lie within ``reach`` of that pose and nearer than ``radius`` to ``(near_x,
    near_y)``: one robot's as two 1-D arrays, N robots' as ``(N, K)`` arrays (each row's first,
    for the most any row has, NaN-padded). Beams with no return or in the blind zone have none."""
    if xp is not MANY:
        (beams,) = np.nonzero(ranges)  # (most beams of a scan read 0.0: nothing near)
        rho = ranges[beams].astype(np.float64)
        ok = (rho >= range_min) & (rho <= reach) & (rho < radius + np.hypot(near_x - x, near_y - y))  # (no nearer than that)
        rho, angle = rho[ok], theta + bearings[beams[ok]]
        px, py = x + rho * np.cos(angle), y + rho * np.sin(angle)
        keep = np.hypot(px - near_x, py - near_y) < radius
        return px[keep], py[keep]
    rows, beams = np.nonzero(ranges)
    rho = ranges[rows, beams].astype(np.float64)
    ok = (rho >= range_min) & (rho <= reach[rows]) & (rho < (radius + np.hypot(near_x - x, near_y - y))[rows])
    rows, beams, rho = rows[ok], beams[ok], rho[ok]
    angle = theta[rows] + bearings[beams]
    px, py = x[rows] + rho * np.cos(angle), y[rows] + rho * np.sin(angle)
    keep = np.hypot(px - near_x[rows], py - near_y[rows]) < radius[rows]
    rows, px, py = rows[keep], px[keep], py[keep]
    counts = np.bincount(rows, minlength=len(ranges))
    slot = np.arange(len(rows)) - np.repeat(np.cumsum(counts) - counts, counts)  # (rows ascending: np.nonzero's order)
    out_x, out_y = np.full((len(ranges), int(counts.max(initial=0))), np.nan), np.full((len(ranges), int(counts.max(initial=0))), np.nan)
    out_x[rows, slot], out_y[rows, slot] = px, py
    return out_x, out_y


def pad(a: np.ndarray, width: int) -> np.ndarray:
    """``(N, K)`` points NaN-padded to ``(N, width)``."""
    return a if a.shape[1] == width else np.pad(a, ((0, 0), (0, width - a.shape[1])), constant_values=np.nan)


def rate(tau, gamma_max: float, xp: Rows = MANY):
    """The barrier's rate for a loop ``tau`` s old: ``min(gamma_max, 1 / (e tau))``."""
    return xp.minimum(gamma_max, INV_E / xp.maximum(tau, 1e-9))


def speed_bounds(px: np.ndarray, py: np.ndarray, x, y, theta, margin: float, gamma, turn=0.0, xp: Rows = MANY):
    """``(v_lo, v_hi)``: the forward speeds that meet the barrier's condition for every point
    (``margin`` = r + d, the robot's radius plus the safe distance), at pose ``(x, y, theta)``,
    for every heading the robot takes while it turns by ``turn`` rad (its command's omega for
    the period it is held): each point's ``cos(phi)`` is the largest over that arc for the
    speed ahead, the smallest for the speed back."""
    dx, dy = px - xp.beam(x), py - xp.beam(y)
    rho = np.hypot(dx, dy)
    c, s = xp.beam(xp.cos(theta)), xp.beam(xp.sin(theta))
    with np.errstate(invalid="ignore", divide="ignore"):
        along, across = (dx * c + dy * s) / rho, (dy * c - dx * s) / rho  # cos(phi), sin(phi); NaN for no point
        t = xp.beam(turn)
        ct, st = np.cos(t), np.sin(t)
        along2, across2 = along * ct + across * st, across * ct - along * st  # cos, sin of phi - turn: the arc's other end
        passes = (np.sign(across) != np.sign(across2)) | (across == 0.0)  # the heading sweeps over the point's bearing, or its opposite
        ahead = np.where(passes & (along + along2 > 0.0), 1.0, np.maximum(along, along2))  # (|turn| < pi/2: the nearer crossing)
        behind = np.where(passes & (along + along2 < 0.0), -1.0, np.minimum(along, along2))
        room = (xp.beam(gamma) * 0.5) * np.maximum(rho - margin, 0.0)
        v_hi = xp.row_min(np.where(ahead > 0.0, room / ahead, np.inf))
        v_lo = xp.row_max(np.where(behind < 0.0, room / behind, -np.inf))
    return v_lo, v_hi


def limit(v, v_lo, v_hi, xp: Rows = MANY):
    """The command's speed moved as little as possible into ``[v_lo, v_hi]`` (which holds 0)."""
    return xp.minimum(xp.maximum(v, v_lo), v_hi)
