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
out of step). The filter is the same arithmetic for one robot (plain numbers, a scan as a 1-D
array: `points`, `speed_bounds`) and for N (arrays; their scans as their returns only, `Hits`,
and their points each with its row: `points_of_rows`, `speed_bounds_of_rows`): see
`hsi.swarm.rows`.

Cost follows what is near, not N. A point's bound is its room over a cosine of at most 1,
``gamma / 2 * (rho - r - d)``, so a command whose ``|v|`` is below that for the nearest point
is inside ``[v_lo, v_hi]`` and stands: a row whose scan's nearest return (less how far the robot
is from where it was taken) allows its command is not looked at, no point of it computed; of
the rows looked at, a row whose kept points surely allow it is not judged, nor, point by point,
a point that cannot bound the command; one robot's process also tries `surely_allows` (a third
of the arithmetic) first. Each test has a margin for rounding (`SURE`, `TINY`) and can only
leave a command as it is: the commands are the full computation's (`tests/swarm/test_safety.py`
checks the interval against the code before, bit for bit).

`SafetyRows` is the decision core's safety state (`hsi.swarm.core.SwarmCore` holds one), one row
per robot: the plausibility gate on its odometry (`hsi.swarm.plausible`), the watchdog that
says a row stale when its odometry (or, with the filter, its scan) is too old, and this filter's
memory of each row's latest scan and what it changed. The emergency stop holds no state of its
own: it is the grammar's stop (`hsi.swarm.grammar.stop`) for every row, whatever the grammar.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from hsi.compiled import available as can_compile
from hsi.config import RobotConfig
from hsi.swarm.plausible import GateRows, Limits
from hsi.swarm.rows import MANY, Rows

INV_E = 1.0 / math.e
COMPILED_POINTS, COMPILE_AFTER_S = 20_000, 0.3
"""A crowd's points (N robots: `SafetyRows`) are judged compiled (`hsi.swarm.judge`, numba: the
same bits) once numpy has spent ``COMPILE_AFTER_S`` seconds on batches of ``COMPILED_POINTS`` or
more: about what loading numba costs (a small swarm never loads it)."""
SLACK = 0.1
"""m: the filter keeps a scan's points this much farther than they could matter now."""
SURE, TINY = 1.0 - 1e-9, 1e-9
"""A command within this fraction of the bound every point surely allows, and ``TINY`` (m/s, m)
less, is not judged further (the bound's rounding is some 1e-16 of it, and of the coordinates)."""


class Hits(NamedTuple):
    """N robots' scans, only the beams with a return (a scan reads 0.0 on most beams: nothing
    near), in ``row`` order and, within a row, beam order: ``np.nonzero`` of the ``(N, beams)``
    ranges, and the ranges there (float32, as the scans say)."""

    row: np.ndarray  # (H,) intp, ascending
    beam: np.ndarray  # (H,) intp
    rho: np.ndarray  # (H,) float32, m

    @classmethod
    def of(cls, ranges: np.ndarray) -> "Hits":
        """The returns of ``(N, beams)`` ranges."""
        row, beam = np.nonzero(ranges)
        return cls(row, beam, ranges[row, beam])

    @classmethod
    def none(cls) -> "Hits":
        return cls(np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0, np.float32))

    def rows(self, mask: np.ndarray) -> "Hits":
        """The hits of the rows where ``mask`` (a row mask) holds."""
        keep = np.flatnonzero(mask[self.row])
        return Hits(self.row[keep], self.beam[keep], self.rho[keep])


def points(ranges: np.ndarray, x: float, y: float, theta: float, bearings: np.ndarray, range_min: float, reach: float,
           near_x: float, near_y: float, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """The obstacle points of one robot's scan (``ranges``, 1-D) taken at pose ``(x, y, theta)``,
    in the world frame, that lie within ``reach`` of that pose and nearer than ``radius`` to
    ``(near_x, near_y)``: two 1-D arrays, in beam order. Beams with no return or in the blind
    zone have none. N robots: `points_of_rows`, the same arithmetic on their hits."""
    (beams,) = np.nonzero(ranges)  # (most beams of a scan read 0.0: nothing near)
    rho = ranges[beams].astype(np.float64)
    ok = (rho >= range_min) & (rho <= reach) & (rho < radius + np.hypot(near_x - x, near_y - y))  # (no nearer than that)
    rho, angle = rho[ok], theta + bearings[beams[ok]]
    px, py = x + rho * np.cos(angle), y + rho * np.sin(angle)
    keep = np.hypot(px - near_x, py - near_y) < radius
    return px[keep], py[keep]


def points_of_rows(hits: Hits, x, y, theta, bearings: np.ndarray, range_min: float, reach, near_x, near_y, radius
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`points` for N robots (row values ``x`` ... ``radius``, arrays of N) from their scans'
    ``hits``: ``(row, px, py)``, each point with its row, rows ascending, beam order within a
    row. Only the hits are looked at: a robot whose scan saw nothing costs nothing."""
    rows, beams, rho = hits.row, hits.beam, hits.rho.astype(np.float64)
    ok = (rho >= range_min) & (rho <= reach[rows]) & (rho < (radius + np.hypot(near_x - x, near_y - y))[rows])
    rows, beams, rho = rows[ok], beams[ok], rho[ok]
    angle = theta[rows] + bearings[beams]
    px, py = x[rows] + rho * np.cos(angle), y[rows] + rho * np.sin(angle)
    keep = np.hypot(px - near_x[rows], py - near_y[rows]) < radius[rows]
    return rows[keep], px[keep], py[keep]


def rate(tau, gamma_max: float, xp: Rows = MANY):
    """The barrier's rate for a loop ``tau`` s old: ``min(gamma_max, 1 / (e tau))``."""
    return xp.minimum(gamma_max, INV_E / xp.maximum(tau, 1e-9))


def _each_point(dx, dy, c, s, ct, st, half_gamma, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Each point's own ``(v_hi, v_lo)`` (``inf``, ``-inf``: it limits none), from its offset
    ``(dx, dy)`` from the robot, the heading's ``(c, s)`` = (cos, sin), the turn's ``(ct, st)``
    and ``gamma / 2``: the arithmetic of `speed_bounds`, point by point (arrays of the points, or
    numbers broadcast against them)."""
    rho = np.hypot(dx, dy)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        along, across = (dx * c + dy * s) / rho, (dy * c - dx * s) / rho  # cos(phi), sin(phi)
        along2, across2 = along * ct + across * st, across * ct - along * st  # cos, sin of phi - turn: the arc's other end
        passes = (np.sign(across) != np.sign(across2)) | (across == 0.0)  # the heading sweeps over the point's bearing, or its opposite
        ahead = np.where(passes & (along + along2 > 0.0), 1.0, np.maximum(along, along2))  # (|turn| < pi/2: the nearer crossing)
        behind = np.where(passes & (along + along2 < 0.0), -1.0, np.minimum(along, along2))
        room = half_gamma * np.maximum(rho - margin, 0.0)
        return np.where(ahead > 0.0, room / ahead, np.inf), np.where(behind < 0.0, room / behind, -np.inf)


def speed_bounds(px: np.ndarray, py: np.ndarray, x: float, y: float, theta: float, margin: float, gamma: float,
                 turn: float = 0.0) -> tuple[float, float]:
    """``(v_lo, v_hi)``: the forward speeds that meet the barrier's condition for every point
    (``margin`` = r + d, the robot's radius plus the safe distance), at pose ``(x, y, theta)``,
    for every heading the robot takes while it turns by ``turn`` rad (its command's omega for
    the period it is held): each point's ``cos(phi)`` is the largest over that arc for the
    speed ahead, the smallest for the speed back. One robot (numbers, 1-D points); N robots:
    `speed_bounds_of_rows`."""
    hi, lo = _each_point(px - x, py - y, np.cos(theta), np.sin(theta), np.cos(turn), np.sin(turn), gamma * 0.5, margin)
    return float(np.max(lo, initial=-np.inf)), float(np.min(hi, initial=np.inf))


def speed_bounds_of_rows(row: np.ndarray, px: np.ndarray, py: np.ndarray, x, y, theta, margin: float, gamma, turn,
                         n: int) -> tuple[np.ndarray, np.ndarray]:
    """`speed_bounds` for N robots (row values, arrays of ``n``) from points each given with
    its ``row`` (any order): ``(v_lo, v_hi)`` of ``n`` rows, ``-inf`` and ``inf`` for a row
    with no point. The same arithmetic, point by point; only the points cost anything."""
    th, t = theta[row], np.broadcast_to(turn, np.shape(x))[row]  # (numpy computes an entry as it computes a number: as one robot's)
    hi, lo = _each_point(px - x[row], py - y[row], np.cos(th), np.sin(th), np.cos(t), np.sin(t), gamma[row] * 0.5, margin)
    v_hi, v_lo = np.full(n, np.inf), np.full(n, -np.inf)
    np.minimum.at(v_hi, row, hi)
    np.maximum.at(v_lo, row, lo)
    return v_lo, v_hi


def surely_allows(px: np.ndarray, py: np.ndarray, x: float, y: float, theta: float, margin: float, gamma: float,
                  turn: float, v: float) -> bool:
    """True when `speed_bounds`' interval surely holds the speed ``v`` (one robot): a point's
    bound is its room over the largest cosine of its bearing along the turn (the smallest, for
    a speed back), and that cosine is at most the one at the start plus ``|turn| + turn^2``
    (``|d cos| <= |d phi|``, and the ends' cosines as computed; `SURE` and `TINY` for rounding).
    A third of the arithmetic; False says nothing (judge then)."""
    if v == 0.0:  # (the interval always holds 0)
        return True
    dx, dy = px - x, py - y
    rho = np.hypot(dx, dy)
    with np.errstate(invalid="ignore", divide="ignore"):
        along = (dx * np.cos(theta) + dy * np.sin(theta)) / rho  # (nan at rho = 0: not sure)
    room = (gamma * 0.5) * np.maximum(rho - margin, 0.0)
    cosine = (along if v > 0.0 else -along) + (abs(turn) + turn * turn)
    return bool(np.all(room * SURE - TINY >= abs(v) * cosine))


def limit(v, v_lo, v_hi, xp: Rows = MANY):
    """The command's speed moved as little as possible into ``[v_lo, v_hi]`` (which holds 0)."""
    return xp.minimum(xp.maximum(v, v_lo), v_hi)


class SafetyRows:
    """What keeps robots ``0..n-1`` of a core safe, one row each (`hsi.swarm.rows`: arrays for N
    robots, numbers for one): the gate on their odometry (``gate``, `GateRows`), the watchdog's
    ``stale`` (and why: ``stale_why``, 0 the odometry, 1 the scan) and, with the filter on
    (``filter``), each row's latest scan, the pose it was taken from (the odometry nearest its
    stamp), the obstacle points kept from it in the world frame, and the interventions."""

    def __init__(self, c: RobotConfig, limits: Limits, n: int, xp: Rows = MANY) -> None:
        self.c, self.xp, self.n = c, xp, n
        self.gate = GateRows(limits, n, xp)
        self.stale = xp.full(n, False, bool)
        self.stale_why = xp.full(n, 0, np.int8)  # 0: odometry, 1: the scan
        self.first_odom = xp.full(n, float("nan"))  # when the first odometry came: the grace for the first scan starts
        self.period = xp.full(n, 0.1)  # s between the last two odometry stamps: how long a command is held
        self.filter = c.safety.enabled
        lid, sf = c.lidar, c.safety
        self.margin, self.reach = c.radius + sf.distance, sf.reach
        self.scan_range_max = xp.full(n, lid.range_max)  # m, as far as the latest scan was cast
        self.kept_x, self.kept_y, self.kept_radius = xp.full(n, 0.0), xp.full(n, 0.0), xp.full(n, 0.0)  # where, and how far, points were kept
        self.kept_near = xp.full(n, math.inf)  # m, the nearest kept point's distance from where it was kept (inf: none)
        self.beams = lid.beams
        # the latest scans: one robot's ranges as they came (float32), N robots' returns only
        self.scan_ranges = np.zeros(lid.beams, dtype=np.float32) if xp is not MANY else None
        self.scan_hits = Hits.none() if xp is MANY else None
        self.scan_near = xp.full(n, math.inf)  # m, its latest scan's nearest return (inf: none)
        self.scan_angles = (lid.angle_min, lid.angle_increment)
        self.scan_bearings = lid.angle_min + lid.angle_increment * np.arange(lid.beams)
        self.scan_range_min = lid.range_min
        self.scan_stamp = xp.full(n, float("nan"))  # nan: none yet
        self.scan_gap = xp.full(n, float("inf"))  # s between the scan's stamp and the odometry its pose is from
        self.scan_x, self.scan_y, self.scan_theta = xp.full(n, 0.0), xp.full(n, 0.0), xp.full(n, 0.0)
        self.scan_dirty = xp.full(n, False, bool)  # the points are to be computed again (new scan or better pose)
        # the kept points (world frame, m): one robot's as 1-D arrays, N robots' each with its row
        self.pt_row, self.px, self.py = np.zeros(0, np.intp), np.zeros(0), np.zeros(0)
        self.pt_d = np.zeros(0)  # m, N robots' kept points: each one's distance from where it was kept
        self.compiled, self.numpy_s = False, 0.0  # N robots' points judged compiled (`hsi.swarm.judge`); numpy's time on them
        self.interventions = xp.full(n, 0, np.int64)  # commands the filter changed
        self.intervention_dv = xp.full(n, 0.0)  # m/s, how much it changed them, summed

    def watch(self, now: float, odom_stamp, has_pose):
        """The watchdog at ``now``: a row is stale when its odometry is older than
        ``stale_odom_s`` (or none came), or with the filter, its scan older than ``stale_scan_s``
        (or none came ``stale_scan_s`` after the first odometry). The rows whose staleness changed;
        a row with no pose yet is not said stale: it has not started."""
        xp = self.xp
        stale = xp.not_(now - odom_stamp <= self.c.stale_odom_s)  # (nan: no odometry yet, stale)
        why = 0 * self.stale_why
        if self.filter:
            scan_stale = xp.not_(now - xp.where(self.scan_stamp == self.scan_stamp, self.scan_stamp, self.first_odom)
                                 <= self.c.safety.stale_scan_s)
            why = xp.where(stale, 0, xp.where(scan_stale, 1, 0))
            stale = stale | scan_stale
        flip = (stale != self.stale) & has_pose
        if xp.any(flip):
            self.stale = xp.where(flip, stale, self.stale)
            self.stale_why = xp.where(flip & stale, why, self.stale_why)
        return flip

    def on_odom(self, fresh, x, y, theta, stamp, last_stamp, had_pose, now: float) -> None:
        """Odometry for the rows of ``fresh``, admitted by the gate: the rows' poses ``(x, y,
        theta)`` with it, its ``stamp``; ``last_stamp`` and ``had_pose`` as they were before it."""
        xp = self.xp
        where = xp.where
        self.period = where(fresh & had_pose, xp.minimum(xp.maximum(stamp - last_stamp, 0.0), 1.0), self.period)
        self.first_odom = where(fresh & xp.not_(had_pose), now, self.first_odom)
        if self.filter:  # a pose nearer the scan's stamp than the one it has
            nearer = fresh & (abs(stamp - self.scan_stamp) < self.scan_gap)
            if xp.any(nearer):
                self._scan_pose(nearer, x, y, theta, abs(stamp - self.scan_stamp))

    def on_scan(self, fresh, ranges: np.ndarray, stamp, angle_min: float, angle_increment: float, range_min: float,
                range_max: float, x, y, theta, odom_stamp, has_pose) -> bool:
        """A new scan for the rows of ``fresh`` (``ranges`` as `Scan.array`, one robot; N robots:
        ``(N, beams)``, or their `Hits`; rows outside ``fresh`` are ignored), with the rows' latest
        poses and their stamps; False (and ignored) when it has not the beams of the robots'
        scanner (`hsi.config.LidarConfig`): `Hits` say nothing of that, their sender checks it."""
        xp = self.xp
        if not isinstance(ranges, Hits) and np.shape(ranges)[-1] != len(self.scan_bearings):
            return False
        if angle_min != self.scan_angles[0] or angle_increment != self.scan_angles[1]:
            self.scan_angles = (angle_min, angle_increment)
            self.scan_bearings = angle_min + angle_increment * np.arange(len(self.scan_bearings))
        self.scan_range_min = range_min
        self.scan_range_max = xp.where(fresh, range_max, self.scan_range_max)
        if xp is not MANY:  # (one robot: a scan is always its own)
            self.scan_ranges = ranges
            seen = ranges[ranges >= range_min]
            self.scan_near = float(seen.min()) if len(seen) else math.inf
        else:
            hits = ranges if isinstance(ranges, Hits) else Hits.of(np.asarray(ranges))
            if not np.all(fresh):  # the other rows keep theirs
                hits, old = hits.rows(fresh), self.scan_hits.rows(~fresh)
                order = np.argsort(np.concatenate([old.row, hits.row]), kind="stable")  # (rows ascending again)
                hits = Hits(*(np.concatenate([a, b])[order] for a, b in zip(old, hits)))
            self.scan_hits = hits
            near = np.full(self.n, np.inf)  # each row's nearest return (rows ascend: one reduction per run of a row)
            row, rho = hits.row, hits.rho
            if len(rho) and not (valid := rho >= range_min).all():
                row, rho = row[valid], rho[valid]
            if len(row):
                first = np.flatnonzero(np.concatenate(([True], row[1:] != row[:-1])))
                near[row[first]] = np.minimum.reduceat(rho, first)
            self.scan_near = np.where(fresh, near, self.scan_near)
        self.scan_stamp = xp.where(fresh, stamp, self.scan_stamp)
        self.scan_gap = xp.where(fresh, float("inf"), self.scan_gap)
        self._scan_pose(fresh & has_pose, x, y, theta, abs(odom_stamp - stamp))
        return True

    # -- N robots' points: numpy, or compiled for a crowd (`hsi.swarm.judge`) -------------------
    def _keep_points(self, dirty, reach, x, y, radius) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """`points_of_rows` of the ``dirty`` rows' hits, each point's distance from the row's pose
        now, and each row's nearest (inf: none)."""
        hits = self.scan_hits
        if self.compiled:
            from hsi.swarm.judge import keep_points

            limit = radius + np.hypot(x - self.scan_x, y - self.scan_y)  # (as points_of_rows computes it)
            return keep_points(hits.row, hits.beam, hits.rho, dirty, self.scan_x, self.scan_y, self.scan_theta, self.scan_bearings,
                               float(self.scan_range_min), reach, limit, x, y, radius)
        started = time.perf_counter()
        row, px, py = points_of_rows(hits.rows(dirty), self.scan_x, self.scan_y, self.scan_theta, self.scan_bearings,
                                     self.scan_range_min, reach, x, y, radius)
        d = np.hypot(px - x[row], py - y[row])
        near = np.full(self.n, math.inf)
        np.minimum.at(near, row, d)
        self._count(len(hits.row), time.perf_counter() - started)
        return row, px, py, d, near

    def _bounds(self, judge, far, x, y, theta, gamma, turn) -> tuple[np.ndarray, np.ndarray]:
        """`speed_bounds_of_rows` of the kept points of the rows of ``judge`` that lie within
        their row's ``far`` of it (m): those that might bound the command."""
        if self.compiled:
            from hsi.swarm.judge import bounds_within

            turn = np.broadcast_to(turn, np.shape(x)).astype(float)  # (a row's turn each, as the loop reads them)
            return bounds_within(self.pt_row, self.px, self.py, self.pt_d, judge, far, x, y, theta, self.margin, gamma, turn, self.n)
        started = time.perf_counter()
        judged = np.flatnonzero(judge[self.pt_row] & (self.pt_d <= far[self.pt_row])) if len(self.pt_row) else self.pt_row
        out = speed_bounds_of_rows(self.pt_row[judged], self.px[judged], self.py[judged], x, y, theta, self.margin, gamma, turn, self.n)
        self._count(len(self.pt_row), time.perf_counter() - started)
        return out

    def _count(self, points: int, took: float) -> None:
        """The numpy path took ``took`` s on ``points`` points: a crowd's turn to run compiled once
        its points have cost what loading numba does (`COMPILE_AFTER_S`)."""
        if points >= COMPILED_POINTS:
            self.numpy_s += took
            self.compiled = self.numpy_s >= COMPILE_AFTER_S and can_compile()  # (without numba: numpy throughout)

    def _scan_pose(self, rows, x, y, theta, gap) -> None:
        """The poses ``(x, y, theta)`` are where the scans of ``rows`` were taken from (``gap`` s apart)."""
        where = self.xp.where
        self.scan_x, self.scan_y, self.scan_theta = where(rows, x, self.scan_x), where(rows, y, self.scan_y), where(rows, theta, self.scan_theta)
        self.scan_gap = where(rows, gap, self.scan_gap)
        self.scan_dirty = self.scan_dirty | rows

    def guard(self, go, x, y, theta, stamp, now: float, v, omega):
        """The filter on the commands of the rows of ``go`` at the poses ``(x, y, theta)`` (the
        odometry's ``stamp``): a row with no usable scan stops; the others' speeds are limited.
        Interventions are counted.

        A scan's points within reach are kept only as far as they could limit the speed now
        (``margin + 2 max_v / gamma``, and `SLACK` m more), measured from where the robot is
        when they are kept; they are kept again (from the scan) when the robot has moved, or its
        latency grown, so far that one left out might count: the commands are what all the
        points give, at a fraction of the cost. Only the rows whose command something near
        might change are looked at, and only their points that might change it are judged
        (the module's docstring says why that gives the same commands)."""
        xp, c = self.xp, self.c
        reach = xp.minimum(self.reach, self.scan_range_max)  # (a scan cast less far than the reach: as far as it was cast)
        tau = (now - self.scan_stamp) + 2.0 * xp.maximum(now - stamp, 0.0) + self.period  # s, the loop's latency (nan: no scan)
        gamma = rate(tau, c.safety.gamma_max, xp)
        need = self.margin + 2.0 * c.max_v / gamma  # m: a point farther than this cannot limit the speed
        usable = go & (self.scan_gap < float("inf")) & (tau <= (reach - self.margin) / (2.0 * c.max_v))
        # A row whose command is surely inside its interval need not be judged: a point's bound is
        # its room over a cosine of at most 1, gamma / 2 * (rho - margin), and no point of its
        # scan is nearer to it now than the scan's nearest return less how far it is from where
        # the scan was taken (less a hair for rounding: `SURE`, `TINY`). Its command is the same.
        far = self.scan_near - xp.hypot(x - self.scan_x, y - self.scan_y, 0.0) - self.margin
        looked = usable & xp.not_(abs(v) <= (gamma * 0.5) * xp.maximum(far, 0.0) * SURE - TINY)  # (nan: looked at)
        if xp is not MANY and usable and not looked:  # (one robot: its command stands, nothing else to do)
            return v, omega
        moved = xp.hypot(x - self.kept_x, y - self.kept_y, self.kept_radius)
        self.scan_dirty = self.scan_dirty | (go & (need + moved > self.kept_radius) & (self.kept_radius < reach))
        if xp.any(self.scan_dirty & looked):  # obstacle points in the world frame, from the scan's pose (rows looked at only)
            radius = xp.minimum(reach, need + SLACK)
            dirty = self.scan_dirty & looked
            if xp is MANY:  # only the dirty rows' hits are looked at; the other rows keep their points
                row, px, py, d, near = self._keep_points(dirty, reach, x, y, radius)  # d: each point's distance from where it is kept
                self.kept_near = np.where(dirty, near, self.kept_near)
                if len(self.pt_row) and not np.all(dirty):
                    keep = np.flatnonzero(~dirty[self.pt_row])
                    row, px, py, d = (np.concatenate([a[keep], b]) for a, b in
                                      ((self.pt_row, row), (self.px, px), (self.py, py), (self.pt_d, d)))
                self.pt_row, self.pt_d = row, d
            else:
                px, py = points(self.scan_ranges, self.scan_x, self.scan_y, self.scan_theta, self.scan_bearings,
                                self.scan_range_min, reach, x, y, radius)
                self.kept_near = float(np.min(np.hypot(px - x, py - y), initial=math.inf))
            self.px, self.py = px, py
            self.kept_x, self.kept_y = xp.where(dirty, x, self.kept_x), xp.where(dirty, y, self.kept_y)
            self.kept_radius = xp.where(dirty, radius, self.kept_radius)
            self.scan_dirty = self.scan_dirty & xp.not_(dirty)
        turn = omega * self.period
        # the same argument on the kept points: every one is at least kept_near - moved away now
        clear = (gamma * 0.5) * xp.maximum(self.kept_near - moved - self.margin, 0.0)
        judge = looked & xp.not_(abs(v) <= clear * SURE - TINY)
        if xp is MANY:  # only the rows that drive and have a point near enough to matter are judged, all in one batch
            # and of their points only those that might bound the command (the same argument, point by point)
            far = (self.margin + (abs(v) + TINY) / (gamma * 0.5) + moved) / SURE + TINY
            v_lo, v_hi = self._bounds(judge, far, x, y, theta, gamma, turn)
        elif judge and len(self.px) and not surely_allows(self.px, self.py, x, y, theta, self.margin, gamma, turn, v):
            v_lo, v_hi = speed_bounds(self.px, self.py, x, y, theta, self.margin, gamma, turn)
        else:  # nothing near enough to matter (the open field's usual tick)
            v_lo, v_hi = -math.inf, math.inf
        limited = xp.where(usable, limit(v, v_lo, v_hi, xp), 0.0)
        omega = xp.where(usable, omega, 0.0)
        changed = go & (limited != v)
        if xp.any(changed):
            self.interventions = self.interventions + changed
            self.intervention_dv = self.intervention_dv + xp.where(changed, abs(limited - v), 0.0)
        return limited, omega
