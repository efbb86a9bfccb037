"""The scanner's inner loop, compiled (numba): every scanning robot's beams against what is near it.

`hsi.world.lidar.Lidar.returns` calls `cast` once a scan. It does, robot by robot, what the
numpy path (`Lidar.returns_numpy`, kept as the reference) does for all robots at once, with the
same arithmetic in the same order, so the readings are the same bit for bit
(`tests/world/test_lidar.py`): the robots within ``reach + radius`` from the grid the caller
sorted, each one's circle against the beams of its angular window (``half`` rad either side of
its bearing, widened by ``margin`` beams: `hsi.world.lidar.MARGIN`), each wall box within
``reach`` against the beams of its clipped window by the slab test, the least hit per beam in float32, then the noise from the
table, the blind zone and ``range_max``. A robot with nothing near costs its grid lookup.

Compiled once per machine (``cache=True``: numba keeps the machine code beside this file, in
``__pycache__``; the first scan after an install takes a second or two longer).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

RUNS = 64  # runs of beams a row keeps track of; a row with more has every beam looked at


@njit(cache=True, error_model="numpy")
def _window(bearing: float, half: float, angle_min: float, inc: float, period: float, beams: int,
            wraps: np.ndarray, margin: float, lo_out: np.ndarray, hi_out: np.ndarray) -> int:
    """The beams within ``half`` rad of ``bearing`` (the scanner's frame) as runs ``lo..hi``
    (inclusive) in ``lo_out``/``hi_out``, one per revolution the window falls in; their number."""
    centre = np.mod((bearing - angle_min) / inc, period)
    w = half / inc + margin
    if 2 * w >= period:  # the whole revolution: every beam once
        lo_out[0], hi_out[0] = 0, beams - 1
        return 1
    m = 0
    for shift in wraps:
        lo = max(math.ceil(centre - w + shift * period), 0)
        hi = min(math.floor(centre + w + shift * period), beams - 1)
        if hi >= lo:
            lo_out[m], hi_out[m] = lo, hi
            m += 1
    return m


@njit(cache=True, parallel=True, error_model="numpy")
def cast(x: np.ndarray, y: np.ndarray, theta: np.ndarray, cos_t: np.ndarray, sin_t: np.ndarray, robots: np.ndarray,
         reach: float, radius: float, cos_b: np.ndarray, sin_b: np.ndarray, angle_min: float, inc: float, period: float,
         wraps: np.ndarray, margin: float,
         boxes: np.ndarray, by_cell: np.ndarray, order: np.ndarray, height: int, x_min: float, y_min: float,
         normals: np.ndarray, offset: int, noise: bool, knee: np.float32, noise_m: np.float32, fraction: np.float32,
         range_min: np.float32, range_max: np.float32, chunks: int, room: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(flat, reading, counts)`` of the beams of ``robots`` that read a return (`Lidar.returns`),
    and how many each of ``chunks`` runs of rows gave; the rows are cast a run at a time on every
    core, each run into ``room`` places of its own (``flat`` is empty and a count is -1 where a
    run's did not fit: the caller tries again with more room).

    ``cos_t``, ``sin_t``: numpy's cosine and sine of ``theta`` (the only trigonometry a reading
    depends on; the windows' only choose which beams are tried, with ``margin`` to spare).
    ``by_cell`` and ``order``: every robot's grid key (cells of ``reach + radius``, numbered
    column by column from ``(x_min, y_min)``, ``height`` cells a column) sorted, and the robots
    in that order."""
    n = len(robots)
    flat_buf, r_buf = np.empty(chunks * room, np.int64), np.empty(chunks * room, np.float32)
    ends = np.empty(chunks, np.int64)
    for chunk in prange(chunks):
        ends[chunk] = _cast_rows(chunk * n // chunks, (chunk + 1) * n // chunks, chunk * room, (chunk + 1) * room,
                                 flat_buf, r_buf, x, y, theta, cos_t, sin_t, robots, reach, radius, cos_b, sin_b, angle_min, inc,
                                 period, wraps, margin, boxes, by_cell, order, height, x_min, y_min, normals, offset, noise,
                                 knee, noise_m, fraction, range_min, range_max)
    counts = np.empty(chunks, np.int64)
    total = 0
    for chunk in range(chunks):
        counts[chunk] = ends[chunk] - chunk * room if ends[chunk] >= 0 else -1
        total += max(counts[chunk], 0)
    if (counts < 0).any():
        return np.empty(0, np.int64), np.empty(0, np.float32), counts
    flat_out, r_out = np.empty(total, np.int64), np.empty(total, np.float32)
    at = 0
    for chunk in range(chunks):
        flat_out[at:at + counts[chunk]] = flat_buf[chunk * room:chunk * room + counts[chunk]]
        r_out[at:at + counts[chunk]] = r_buf[chunk * room:chunk * room + counts[chunk]]
        at += counts[chunk]
    return flat_out, r_out, counts


@njit(cache=True, error_model="numpy")
def _cast_rows(first: int, last: int, start: int, stop: int, flat_out: np.ndarray, r_out: np.ndarray, x: np.ndarray,
               y: np.ndarray, theta: np.ndarray, cos_t: np.ndarray, sin_t: np.ndarray, robots: np.ndarray, reach: float, radius: float,
               cos_b: np.ndarray, sin_b: np.ndarray, angle_min: float, inc: float, period: float, wraps: np.ndarray,
               margin: float, boxes: np.ndarray, by_cell: np.ndarray, order: np.ndarray, height: int, x_min: float,
               y_min: float, normals: np.ndarray, offset: int, noise: bool, knee: np.float32, noise_m: np.float32,
               fraction: np.float32, range_min: np.float32, range_max: np.float32) -> int:
    """Rows ``first..last-1`` of `cast` into ``flat_out[start:stop]`` and ``r_out``: where their
    returns end, or -1 when they do not fit."""
    beams = len(cos_b)
    near = reach + radius
    mask = len(normals) - 1
    best = np.full(beams, np.inf, dtype=np.float32)
    lo_run, hi_run = np.empty(len(wraps) + 1, np.int64), np.empty(len(wraps) + 1, np.int64)
    seen_lo, seen_hi = np.empty(RUNS, np.int64), np.empty(RUNS, np.int64)  # the runs of beams a row's targets cover
    count = start
    for row in range(first, last):
        i = robots[row]
        xi, yi, ti = x[i], y[i], theta[i]
        c, s = cos_t[i], sin_t[i]  # (numpy's, as the numpy path's: the same bits on any machine)
        seen = 0  # runs of beams this row's targets cover (more than RUNS: every beam is looked at)
        # other robots' bodies within reach: the scanner's cell and the eight around it
        cx = int(np.floor((xi - x_min) / near))
        cy = int(np.floor((yi - y_min) / near))
        for col in (cx - 1, cx, cx + 1):
            key = col * height + cy + 1
            a = np.searchsorted(by_cell, key - 1, "left")
            b = np.searchsorted(by_cell, key + 1, "right")
            for at in range(a, b):
                j = order[at]
                dx, dy = x[j] - xi, y[j] - yi
                if j == i or not (dx * dx + dy * dy <= near * near):
                    continue
                fx, fy = c * dx + s * dy, c * dy - s * dx  # the other centre in the scanner's frame
                q = fx * fx + fy * fy - radius * radius  # <= 0: the scanner's centre is inside that body
                half = math.pi if q <= 0 else np.arcsin(min(radius / np.sqrt(q + radius * radius), 1.0))
                runs = _window(np.arctan2(fy, fx), half, angle_min, inc, period, beams, wraps, margin, lo_run, hi_run)
                seen = _note(lo_run, hi_run, runs, seen_lo, seen_hi, seen)
                for m in range(runs):
                    for k in range(lo_run[m], hi_run[m] + 1):
                        # the ray t * u meets |p - f| = r at t = b -+ sqrt(b^2 - q): a hit when the
                        # far root is ahead, at the near root (0 from inside)
                        bk = fx * cos_b[k] + fy * sin_b[k]
                        root = np.sqrt(bk * bk - q)  # NaN: the line misses the circle
                        if not (bk + root >= 0):
                            continue
                        t = max(bk - root, 0.0)
                        if t <= reach:
                            t32 = np.float32(t)
                            if t32 < best[k]:
                                best[k] = t32
        # wall and boundary boxes within reach
        for m_box in range(len(boxes)):
            x0, y0, x1, y1 = boxes[m_box, 0], boxes[m_box, 1], boxes[m_box, 2], boxes[m_box, 3]
            gx = max(max(x0 - xi, xi - x1), 0.0)
            gy = max(max(y0 - yi, yi - y1), 0.0)
            if not (gx * gx + gy * gy <= reach * reach):
                continue
            # the box clipped to the square of half-side reach around the robot covers every beam that can hit
            cx0, cx1 = max(x0, xi - reach) - xi, min(x1, xi + reach) - xi
            cy0, cy1 = max(y0, yi - reach) - yi, min(y1, yi + reach) - yi
            mid = np.arctan2((cy0 + cy1) / 2, (cx0 + cx1) / 2)
            lo_a, hi_a = np.inf, -np.inf
            for ccx, ccy in ((cx0, cy0), (cx1, cy0), (cx1, cy1), (cx0, cy1)):
                rel = np.mod(np.arctan2(ccy, ccx) - mid + math.pi, 2 * math.pi) - math.pi
                lo_a, hi_a = min(lo_a, rel), max(hi_a, rel)
            if (x0 <= xi) and (xi <= x1) and (y0 <= yi) and (yi <= y1):
                bearing, half = 0.0, math.pi
            else:
                bearing, half = mid + (lo_a + hi_a) / 2 - ti, (hi_a - lo_a) / 2
            runs = _window(bearing, half, angle_min, inc, period, beams, wraps, margin, lo_run, hi_run)
            seen = _note(lo_run, hi_run, runs, seen_lo, seen_hi, seen)
            for m in range(runs):
                for k in range(lo_run[m], hi_run[m] + 1):
                    # slab test along u (world frame)
                    cb, sb = cos_b[k], sin_b[k]
                    ux, uy = c * cb - s * sb, s * cb + c * sb
                    tx0, tx1 = (x0 - xi) / ux, (x1 - xi) / ux
                    ty0, ty1 = (y0 - yi) / uy, (y1 - yi) / uy
                    enter = _fmax(_fmin(tx0, tx1), _fmin(ty0, ty1))
                    leave = _fmin(_fmax(tx0, tx1), _fmax(ty0, ty1))
                    t = max(enter, 0.0)
                    if (enter <= leave) and (leave >= 0) and (t <= reach):
                        t32 = np.float32(t)
                        if t32 < best[k]:
                            best[k] = t32
        # this row's first hits, beam by beam over the runs covered (in order, each beam once):
        # noise, then the blind zone and range_max read no return
        if seen == 0:
            continue
        if count + beams > stop:
            return -1
        if seen > RUNS:
            seen_lo[0], seen_hi[0], seen = 0, beams - 1, 1
        _sort_runs(seen_lo, seen_hi, seen)
        done = -1  # beams up to this one are emitted
        for m in range(seen):
            for k in range(max(seen_lo[m], done + 1), seen_hi[m] + 1):
                r = best[k]
                if r == np.inf:
                    continue
                best[k] = np.inf
                flat = row * beams + k
                if noise:
                    z = normals[(offset + flat) & mask]
                    std = noise_m if r <= knee else fraction * r
                    r = r + std * z
                if r >= range_min and r <= range_max:
                    flat_out[count], r_out[count] = flat, r
                    count += 1
            done = max(done, seen_hi[m])
    return count


@njit(cache=True)
def _note(lo: np.ndarray, hi: np.ndarray, runs: int, seen_lo: np.ndarray, seen_hi: np.ndarray, seen: int) -> int:
    """Add the runs ``lo[:runs]..hi[:runs]`` to a row's list; its new length (past `RUNS`: full, uncounted)."""
    for m in range(runs):
        if seen < RUNS:
            seen_lo[seen], seen_hi[seen] = lo[m], hi[m]
        seen += 1
    return seen


@njit(cache=True)
def _sort_runs(lo: np.ndarray, hi: np.ndarray, n: int) -> None:
    """Sort the first ``n`` runs by their first beam (insertion sort: a row has a handful)."""
    for a in range(1, n):
        key_lo, key_hi, b = lo[a], hi[a], a - 1
        while b >= 0 and lo[b] > key_lo:
            lo[b + 1], hi[b + 1] = lo[b], hi[b]
            b -= 1
        lo[b + 1], hi[b + 1] = key_lo, key_hi


@njit(cache=True)
def _fmin(a: float, b: float) -> float:
    """``np.fmin``: the lesser, a NaN ignored."""
    if a != a:
        return b
    if b != b:
        return a
    return min(a, b)


@njit(cache=True)
def _fmax(a: float, b: float) -> float:
    """``np.fmax``: the greater, a NaN ignored."""
    if a != a:
        return b
    if b != b:
        return a
    return max(a, b)
