"""Each robot's simulated laser scanner: the TurtleBot3 Burger's LDS-01 (`hsi.config.LidarConfig`).

Beam ``k`` of robot ``i`` leaves the robot's centre along the bearing
``theta_i + angle_min + k * angle_increment`` (rad, counter-clockwise from the arena's +x) and
reads the distance (m) from the centre to the first thing it meets: another robot's body (a
circle of ``cfg.robot.radius`` at that robot's pose), a wall box or a boundary box, as the
world's pymunk space holds them. The robot's own body is not seen. As the LDS-01's ROS driver
publishes it, 0.0 means no return:

| first hit at (m)              | reads                                  |
|-------------------------------|----------------------------------------|
| none within ``range_max``     | 0.0                                    |
| nearer than ``range_min``     | 0.0 (the blind zone hides what is behind it too) |
| otherwise ``r``               | ``r + noise``, then the same two rules on the noisy value |

Noise is Gaussian, std ``noise_m`` for true ranges up to ``noise_knee_m`` and
``noise_fraction * r`` beyond, read from a table of 2^20 standard normal draws made once from the scanner's seed, at a new random offset every call, one entry per beam (applied to the hits),
robot by robot and beam by beam in order (same seed and same calls: same ranges). A robot whose
centre lies inside an obstacle (bodies overlapping: never in a world that steps) reads 0.0 on
every beam, as pymunk's query meets the obstacle at distance 0.

Three implementations of that one geometry:
- `Lidar.returns` (and `Lidar.ranges`, laid out from it) compiled for big swarms or long runs
  (`Lidar.compile_when`; `hsi.world.cast`, numba): robot by robot, only what is near is cast, the other
  robots within ``horizon + radius`` (from a grid) and boxes within ``horizon``, each against the
  beams of the angular window it covers, in runs of rows shared among the cores. On the 2-core
  development machine, the field's block (every robot 0.6 m from four others) takes 0.7 ms a
  scan of 1000 robots with a 0.66 m horizon, 5.5 ms for 10 000 (`scripts/bench_lidar.py --compiled`).
- `Lidar.returns_numpy`, the same arithmetic for every robot and beam at once: ray against circle
  in closed form, ray against axis-aligned box by the slab test. Smaller scans take it (it needs
  no compiler: numba's first call in a process costs some 0.1 s), and the compiled path is tested
  against it bit for bit. 2.6 ms for the block of 1000, 27 ms for 10 000.
- `Lidar.ranges_pymunk`, the reference: pymunk's ``segment_query_first`` beam by beam (2-4 us a
  beam: 30 to 170 times slower), on a copy of the world's static shapes with a circle per robot
  at the given poses, each robot's own circle skipped by a `pymunk.ShapeFilter` group. The
  world's space and shapes are never touched. For tests and benchmarks.

The scanner reads the world's current space when it scans, so it stays valid across
``world.reset()``; it needs a reset world. Units: metres, radians, seconds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np
import pymunk

from hsi.compiled import available as can_compile
from hsi.config import LidarConfig
from hsi.messages import Scan, ScanBatch
from hsi.world.grid import cells, neighbours as _neighbours, runs as _runs
from hsi.world.sim import World

MARGIN = 1e-6  # beams: a window is widened by this much so that rounding never drops a grazing beam
_CHUNK = 8192  # beams cast at once: temporaries of 64 kB stay in cache and off fresh pages (10-25 % faster than all at once)

# One kind of obstacle near the scanners: each pair's (scanner, obstacle) angular window in the
# scanner's frame, ``(bearing rad, half-width rad)``, and the function that casts a chunk of the
# pairs' beams at them: ``(pair, beam) -> (flat index robot * beams + beam, distance m)`` of the hits.
_Targets = tuple[tuple[np.ndarray, np.ndarray], Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]]


COMPILED_FROM, LOAD_S, SPEEDUP, CHUNKS = 256, 0.3, 2.5, 32
"""The compiled scan (`hsi.world.cast`): never for fewer than ``COMPILED_FROM`` scanners; loading
numba and its first call cost about ``LOAD_S`` seconds a process; then a scan takes about
1 / ``SPEEDUP`` of the numpy path's time on one core (2.5-3 measured, `scripts/bench_lidar.py`), cast
in ``CHUNKS`` runs of rows shared among the cores."""

THREADS: int | None = None
"""Threads the compiled scan may use (None: every core numba has; a sweep's run: 1)."""

NOISE_TABLE = 1 << 20  # (a power of two)
"""Standard normal draws a scanner makes once, from its seed; each call reads them from a fresh
random offset, beam by beam (1000 robots x 360 beams fresh at every scan cost more than the rays)."""


class Lidar:
    """The LDS-01 of every robot of ``world``, with its own noise generator (seeded by ``seed``)."""

    def __init__(self, world: World, cfg: LidarConfig, *, seed: int | Sequence[int] | np.random.SeedSequence | None = None) -> None:
        self.world, self.cfg = world, cfg
        self.radius = world.cfg.robot.radius
        self.rng = np.random.default_rng(seed)
        self._normals = self.rng.standard_normal(NOISE_TABLE, dtype=np.float32)  # the noise, drawn once (see _read)
        a = cfg.angle_min + cfg.angle_increment * np.arange(cfg.beams)
        self._cos, self._sin = np.cos(a), np.sin(a)  # (B,) beam directions in the robot's frame
        self._period = 2 * math.pi / cfg.angle_increment  # beams per revolution (need not be an integer)
        self._wraps = np.arange(-1, math.ceil(cfg.beams / self._period) + 1)  # revolutions a window may fall in
        self._space: pymunk.Space | None = None  # the world's space the boxes were read from
        self._boxes = np.zeros((0, 4))
        self._mirror: _Mirror | None = None
        self.compiled_from = COMPILED_FROM  # (tests set it)
        self.compiled = False  # scans run compiled from now on
        self.numpy_s = 0.0  # s spent on the numpy path's scans of compiled_from robots or more
        self.scans_left: int | None = None  # at most this many scans remain in the run (None: not known)
        self._room = 0  # returns each run of rows of the compiled path has room for (the last scan's most, and more)

    # -- the world's geometry, read lazily -----------------------------------------------------
    @property
    def boxes(self) -> np.ndarray:
        """``(K, 4)`` of ``(x0, y0, x1, y1)`` m: every static box of the world's current space
        (walls and the arena's boundary), read when the space changes (after a reset)."""
        space = self.world.space
        if space is None:
            raise RuntimeError("call world.reset() before scanning")
        if space is not self._space:
            boxes = []
            for shape in space.shapes:
                if shape.body.body_type != pymunk.Body.STATIC:
                    continue
                bb = shape.bb
                corners = {(bb.left, bb.bottom), (bb.right, bb.bottom), (bb.right, bb.top), (bb.left, bb.top)}
                if not isinstance(shape, pymunk.Poly) or {tuple(v) for v in shape.get_vertices()} != corners:
                    raise ValueError(f"the lidar sees axis-aligned boxes only; a static {type(shape).__name__} in {bb} is not one")
                boxes.append((bb.left, bb.bottom, bb.right, bb.top))
            self._boxes, self._space = np.array(boxes, dtype=float).reshape(-1, 4), space
        return self._boxes

    def _check(self, poses: np.ndarray, robots: np.ndarray | None, horizon: float | None) -> tuple[np.ndarray, np.ndarray, float]:
        n = self.world.n
        poses = np.asarray(poses, dtype=float)
        if poses.shape != (n, 3):
            raise ValueError(f"poses must have shape ({n}, 3), every robot of the world, got {poses.shape}")
        if not np.isfinite(poses).all():
            raise ValueError("poses must be finite")
        robots = np.arange(n) if robots is None else np.asarray(robots, dtype=np.intp).reshape(-1)
        if len(robots) and not (0 <= robots.min() and robots.max() < n):
            raise ValueError(f"robots must be ids in 0..{n - 1}")
        reach = self.cfg.range_max if horizon is None else float(horizon)
        if not 0 < reach <= self.cfg.range_max:
            raise ValueError(f"horizon {horizon} m must lie in (0, range_max = {self.cfg.range_max} m]")
        return poses, robots, reach

    # -- the main path: numpy --------------------------------------------------------------------
    def ranges(self, poses: np.ndarray, robots: np.ndarray | None = None, *, horizon: float | None = None,
               noise: bool = True) -> np.ndarray:
        """``(len(robots), beams)`` float32 ranges (m, 0.0 = no return) of ``robots`` (default:
        all, in order), every robot of the world standing at ``poses`` (``(N, 3)`` of x, y, theta).

        ``horizon`` (m, at most ``range_max``) casts the beams only that far: a true range beyond
        it reads 0.0, as if out of range (noise is added after the cut, so a hit just inside the
        horizon may read a little beyond it). For callers that use only near returns (a safety
        filter): in a crowd the cost grows about as fast as the horizon. ``noise=False``: the
        exact ranges, and no draw from the generator. The same readings as `returns`, laid out."""
        flat, r = self.returns(poses, robots, horizon=horizon, noise=noise)
        out = np.zeros((len(poses) if robots is None else np.size(robots)) * self.cfg.beams, dtype=np.float32)
        out[flat] = r
        return out.reshape(-1, self.cfg.beams)

    def returns(self, poses: np.ndarray, robots: np.ndarray | None = None, *, horizon: float | None = None,
                noise: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """`ranges`' beams that read a return, and only those: ``(flat, reading)``, ``flat`` the
        index ``row * beams + beam`` (ascending) into `ranges`' array, ``reading`` its float32
        value (> 0). The cost follows what is near the scanners: a robot with nothing within the
        horizon costs its grid lookup, not a revolution of beams. The same readings as
        `returns_numpy`, bit for bit: numpy until `compile_when` says the compiled path
        (`hsi.world.cast`) will win back what loading it costs."""
        if not self.compiled:
            if (len(poses) if robots is None else np.size(robots)) < self.compiled_from:
                return self.returns_numpy(poses, robots, horizon=horizon, noise=noise)
            started = time.perf_counter()
            out = self.returns_numpy(poses, robots, horizon=horizon, noise=noise)
            took = time.perf_counter() - started
            self.numpy_s += took
            self.compiled = self.compile_when(took) and can_compile()  # (without numba: numpy throughout)
            return out
        from hsi.world.cast import cast  # (numba: loaded by the first big scan only)

        if THREADS is not None:
            import numba

            numba.set_num_threads(min(THREADS, numba.config.NUMBA_NUM_THREADS))

        poses, robots, reach = self._check(poses, robots, horizon)
        cfg = self.cfg
        offset = int(self.rng.integers(NOISE_TABLE)) if noise else 0  # (one draw a call, as `_read`)
        if not len(robots):
            return np.zeros(0, np.intp), np.zeros(0, np.float32)
        x, y, theta = (np.ascontiguousarray(poses[:, k]) for k in range(3))
        grid = cells(x, y, reach + self.radius)  # (the grid `_neighbours` builds, sorted here and searched there)
        f32 = np.float32
        chunks = min(CHUNKS, len(robots))  # (runs of rows, cast on every core)
        room = self._room or 64 * (len(robots) // chunks + 1) + cfg.beams  # (the last scan's most, and more; at first a guess)
        while True:
            flat, r, counts = cast(x, y, theta, np.cos(theta), np.sin(theta), robots, reach, self.radius, self._cos, self._sin,
                                   cfg.angle_min, cfg.angle_increment, self._period, self._wraps, MARGIN,
                                   np.ascontiguousarray(self.boxes), grid.by_cell, grid.order, grid.height, grid.x_min, grid.y_min, self._normals,
                                   offset, noise, f32(cfg.noise_knee_m), f32(cfg.noise_m), f32(cfg.noise_fraction),
                                   f32(cfg.range_min), f32(cfg.range_max), chunks, room)
            if (counts >= 0).all():
                break
            room *= 2  # (a run did not fit: again with twice the room; the noise's offset is drawn once, so the same readings)
        self._room = int(counts.max()) + int(counts.max()) // 4 + cfg.beams  # (the next scan is much like this one)
        return flat, r

    def compile_when(self, took: float) -> bool:
        """Whether to scan compiled from now on, a numpy scan of this size having taken ``took``
        s: when the scans left in the run (`scans_left`, at most until its time limit: the
        world's loop says) would save more than loading numba costs (`LOAD_S`); with no such
        bound, once the numpy scans have cost that much (which costs at most twice the better
        choice, whatever the run's length)."""
        if self.scans_left is None:
            return self.numpy_s >= LOAD_S
        return self.scans_left * took * (1 - 1 / SPEEDUP) > LOAD_S

    def returns_numpy(self, poses: np.ndarray, robots: np.ndarray | None = None, *, horizon: float | None = None,
                      noise: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """`returns` in numpy, every scanner at once (the reference the compiled path is tested
        against; a little slower than it only where few robots are near anything)."""
        poses, robots, reach = self._check(poses, robots, horizon)
        B = self.cfg.beams
        flats, ts = [np.zeros(0, np.intp)], [np.zeros(0, np.float32)]  # every beam's candidate hits, of every target
        if len(robots):
            for (bearing, half), hits in (self._circles(poses, robots, reach), self._boxes_hit(poses, robots, reach)):
                for pair, k in self._window(bearing, half):
                    flat, t = hits(pair, k)
                    flats.append(flat)
                    ts.append(t.astype(np.float32))
        flat, t = np.concatenate(flats), np.concatenate(ts)
        # first hit per beam: the least candidate, on a scratch row per scanner that has any (in row
        # order), when few have one; else on every scanner's row. A row's index moves by whole rows.
        if 8 * len(flat) < len(robots) * B:
            row = flat // B
            seen = np.zeros(len(robots), dtype=bool)
            seen[row] = True
            ids = np.flatnonzero(seen)
            if 2 * len(ids) < len(robots):
                shift = (np.cumsum(seen) - 1 - np.arange(len(robots))) * B  # scratch index - flat index, per scanner
                best = np.full(len(ids) * B, np.inf, dtype=np.float32)
                np.minimum.at(best, flat + shift[row], t)  # (same dtypes: numpy's fast path)
                (at,) = np.nonzero(best < np.inf)
                scratch_row = at // B
                return self._read(at + (ids[scratch_row] - scratch_row) * B, best[at], noise)
        best = np.full(len(robots) * B, np.inf, dtype=np.float32)
        np.minimum.at(best, flat, t)
        (at,) = np.nonzero(best < np.inf)
        return self._read(at, best[at], noise)

    def _circles(self, poses: np.ndarray, robots: np.ndarray, reach: float) -> _Targets:
        """Other robots' bodies within ``reach``: ``((bearing, half), hits)``."""
        r, B = self.radius, self.cfg.beams
        a, j = _neighbours(poses[:, 0], poses[:, 1], robots, reach + r)  # scanner row, robot seen
        x, y, theta = poses[robots.take(a)].T
        dx, dy = poses[j, 0] - x, poses[j, 1] - y
        c, s = np.cos(theta), np.sin(theta)
        fx, fy = c * dx + s * dy, c * dy - s * dx  # the other centre in the scanner's frame
        q = fx * fx + fy * fy - r * r  # <= 0: the scanner's centre is inside that body
        with np.errstate(divide="ignore"):
            half = np.where(q <= 0, math.pi, np.arcsin(np.minimum(r / np.sqrt(q + r * r), 1.0)))
        base = a * B

        def hits(pair: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # the ray t * u meets |p - f| = r at t = b -+ sqrt(b^2 - q), b = f . u; a hit when the
            # far root is ahead, at the near root (0 from inside)
            b = fx.take(pair) * self._cos.take(k) + fy.take(pair) * self._sin.take(k)
            with np.errstate(invalid="ignore"):
                root = np.sqrt(b * b - q.take(pair))  # NaN: the line misses the circle
            ahead = np.flatnonzero(b + root >= 0)
            t = np.maximum(b.take(ahead) - root.take(ahead), 0.0)
            near = np.flatnonzero(t <= reach)
            ahead = ahead.take(near)
            return base.take(pair.take(ahead)) + k.take(ahead), t.take(near)

        return (np.arctan2(fy, fx), half), hits

    def _boxes_hit(self, poses: np.ndarray, robots: np.ndarray, reach: float) -> _Targets:
        """Wall and boundary boxes within ``reach``: ``((bearing, half), hits)``."""
        boxes, xy = self.boxes, poses[robots, :2]
        gx = np.maximum(np.maximum(boxes[None, :, 0] - xy[:, None, 0], xy[:, None, 0] - boxes[None, :, 2]), 0.0)
        gy = np.maximum(np.maximum(boxes[None, :, 1] - xy[:, None, 1], xy[:, None, 1] - boxes[None, :, 3]), 0.0)
        a, m = np.nonzero(gx * gx + gy * gy <= reach * reach)  # (S, K) -> the pairs near enough
        x, y, theta = poses[robots.take(a)].T
        x0, y0, x1, y1 = boxes[m].T
        # The angular window: the part of the box within reach lies in the square of half-side
        # reach around the robot, so the box clipped to that square covers every beam that can hit.
        cx0, cx1 = np.maximum(x0, x - reach) - x, np.minimum(x1, x + reach) - x
        cy0, cy1 = np.maximum(y0, y - reach) - y, np.minimum(y1, y + reach) - y
        mid = np.arctan2((cy0 + cy1) / 2, (cx0 + cx1) / 2)
        corners = np.stack([np.arctan2(cy, cx) for cx, cy in ((cx0, cy0), (cx1, cy0), (cx1, cy1), (cx0, cy1))])
        rel = np.mod(corners - mid + math.pi, 2 * math.pi) - math.pi  # (4, P) in (-pi, pi): seen from outside, a box spans < pi
        lo, hi = rel.min(axis=0), rel.max(axis=0)
        inside = (x0 <= x) & (x <= x1) & (y0 <= y) & (y <= y1)
        c, s, base = np.cos(theta), np.sin(theta), a * self.cfg.beams

        def hits(pair: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # slab test along u (world frame): the ray is inside the box from the later of the two
            # entering planes to the earlier of the two leaving ones
            cp, sp, cb, sb = c.take(pair), s.take(pair), self._cos.take(k), self._sin.take(k)
            ux, uy = cp * cb - sp * sb, sp * cb + cp * sb
            px, py = x.take(pair), y.take(pair)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # (a beam along a face: +-inf, as the slab test wants)
                tx0, tx1 = (x0.take(pair) - px) / ux, (x1.take(pair) - px) / ux
                ty0, ty1 = (y0.take(pair) - py) / uy, (y1.take(pair) - py) / uy
            # fmin/fmax skip the NaN of 0/0 (a beam in a face's plane): that axis then bounds nothing
            enter = np.fmax(np.fmin(tx0, tx1), np.fmin(ty0, ty1))
            leave = np.fmin(np.fmax(tx0, tx1), np.fmax(ty0, ty1))
            t = np.maximum(enter, 0.0)  # from inside: a hit at 0, as pymunk's query
            hit = np.flatnonzero((enter <= leave) & (leave >= 0) & (t <= reach))
            return base.take(pair.take(hit)) + k.take(hit), t.take(hit)

        bearing = np.where(inside, 0.0, mid + (lo + hi) / 2 - theta)
        return (bearing, np.where(inside, math.pi, (hi - lo) / 2)), hits

    def _window(self, bearing: np.ndarray, half: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """``(pair, beam)`` for every beam within ``half`` rad of ``bearing`` (rad, in each pair's
        scanner frame), in chunks of about `_CHUNK` beams. A window may wrap around the
        revolution, and a scanner whose beams span more than one revolution sees it in each."""
        B, P = self.cfg.beams, self._period
        centre = np.mod((bearing - self.cfg.angle_min) / self.cfg.angle_increment, P)  # (W,) in beams
        w = half / self.cfg.angle_increment + MARGIN
        shift = self._wraps * P  # (M,)
        lo = np.maximum(np.ceil(centre[:, None] - w[:, None] + shift), 0)  # (W, M)
        hi = np.minimum(np.floor(centre[:, None] + w[:, None] + shift), B - 1)
        full = 2 * w >= P  # the whole revolution: every beam once
        lo[full], hi[full] = 0, -1
        hi[full, 1] = B - 1  # column 1 is shift 0
        lo, length = lo.astype(np.intp).ravel(), np.maximum(hi - lo + 1, 0).astype(np.intp).ravel()
        cuts = np.searchsorted(np.cumsum(length), np.arange(_CHUNK, length.sum(), _CHUNK))
        for first, last in zip([0, *cuts], [*cuts, len(lo)]):
            run, k = _runs(lo[first:last], length[first:last])
            yield (run + first) // len(shift), k

    def _read(self, flat: np.ndarray, r: np.ndarray, noise: bool) -> tuple[np.ndarray, np.ndarray]:
        """First hits (m, float32) at flat indices ``flat`` (ascending) -> the beams that read a
        return and their readings: noise on the hits, then the blind zone and range_max, which
        read 0.0 (no return) and are left out."""
        cfg = self.cfg
        if noise:  # beam k of this call takes draw (offset + k) of the table: what a beam gets depends on no other beam's hit (nor on a horizon)
            offset = int(self.rng.integers(NOISE_TABLE))
            z = self._normals[(offset + flat) & (NOISE_TABLE - 1)]  # (% NOISE_TABLE: a power of two)
            std = np.where(r <= cfg.noise_knee_m, np.float32(cfg.noise_m), np.float32(cfg.noise_fraction) * r)
            r = r + std * z
        keep = np.flatnonzero((r >= cfg.range_min) & (r <= cfg.range_max))
        return flat[keep], r[keep]

    # -- the reference: pymunk, beam by beam -----------------------------------------------------
    def ranges_pymunk(self, poses: np.ndarray, robots: np.ndarray | None = None, *, horizon: float | None = None,
                      noise: bool = True) -> np.ndarray:
        """`ranges` by pymunk's ``segment_query_first``, one query a beam (slow: tests, benchmarks)."""
        poses, robots, reach = self._check(poses, robots, horizon)
        space = self.world.space
        if space is None:
            raise RuntimeError("call world.reset() before scanning")
        if self._mirror is None or self._mirror.source is not space:
            self._mirror = _Mirror(space, self.world.n, self.radius)
        self._mirror.place(poses)
        B, cfg = self.cfg.beams, self.cfg
        best = np.full((len(robots), B), np.inf)
        for row, i in enumerate(robots):
            x, y, theta = poses[i]
            only_others = pymunk.ShapeFilter(group=int(i) + 1)
            for k in range(B):
                a = theta + cfg.angle_min + k * cfg.angle_increment
                info = self._mirror.space.segment_query_first((x, y), (x + reach * math.cos(a), y + reach * math.sin(a)), 0, only_others)
                if info is not None:
                    best[row, k] = info.alpha * reach
        best = best.astype(np.float32).reshape(-1)
        (hit,) = np.nonzero(np.isfinite(best))
        flat, r = self._read(hit, best[hit], noise)
        out = np.zeros(len(robots) * B, dtype=np.float32)
        out[flat] = r
        return out.reshape(len(robots), B)

    # -- messages --------------------------------------------------------------------------------
    def to_scan(self, robot: int, stamp: float, ranges_row: np.ndarray, *, range_max: float | None = None) -> Scan:
        """One robot's `Scan` (``ranges_row``: its ``beams`` ranges, m) stamped ``stamp`` (s)
        (``range_max``: how far it was cast, when less than the scanner's range)."""
        row = np.asarray(ranges_row, dtype="<f4").reshape(-1)
        if len(row) != self.cfg.beams:
            raise ValueError(f"a scan has {self.cfg.beams} beams, got {len(row)}")
        fields = self._fields() | ({} if range_max is None else {"range_max": range_max})
        # (the scanner's own readings, finite and >= 0 by construction: built as validated, not checked again)
        return Scan.model_construct(robot=int(robot), stamp=float(stamp), ranges=row.tobytes(), **fields)

    def to_scans(self, stamp: float, ranges: np.ndarray, *, range_max: float | None = None) -> list[Scan]:
        """`to_scan` of every row of ``(N, beams)`` ranges, robot ``i`` from row ``i``, at once."""
        block = np.ascontiguousarray(ranges, dtype="<f4")
        if block.ndim != 2 or block.shape[1] != self.cfg.beams:
            raise ValueError(f"ranges must have shape (N, {self.cfg.beams}), got {block.shape}")
        fields = self._fields() | ({} if range_max is None else {"range_max": range_max})
        data, size, stamp = block.tobytes(), 4 * self.cfg.beams, float(stamp)
        construct = Scan.model_construct  # (built as validated, as `to_scan`)
        return [construct(robot=i, stamp=stamp, ranges=data[i * size:(i + 1) * size], **fields) for i in range(len(block))]

    def to_sparse_batch(self, robots: np.ndarray, stamp: float, flat: np.ndarray, ranges: np.ndarray, *,
                        range_max: float | None = None) -> ScanBatch:
        """The `ScanBatch` of ``robots`` (ids, in the rows' order) from `returns`' ``(flat, ranges)``:
        only the beams that read a return (``range_max``: how far they were cast)."""
        ids = np.asarray(robots).reshape(-1).tolist()
        fields = self._fields() | ({} if range_max is None else {"range_max": range_max})
        # (`returns`' own readings: finite, > 0, ascending below len(robots) x beams by construction;
        # built as validated, not checked again, as `to_scan`. A receiver over the wire checks it)
        return ScanBatch.model_construct(robot=ids, stamp=float(stamp), beams=self.cfg.beams,
                                         ranges=np.asarray(ranges, dtype="<f4").tobytes(),
                                         index=np.asarray(flat, dtype="<u4").tobytes(), **fields)

    def to_batch(self, robots: np.ndarray, stamp: float, ranges: np.ndarray, *, range_max: float | None = None) -> ScanBatch:
        """The `ScanBatch` of ``robots`` (ids, in the rows' order) from ``(len(robots), beams)`` ranges
        (``range_max``: how far they were cast, when less than the scanner's range)."""
        ids = [int(i) for i in np.asarray(robots).reshape(-1)]
        block = np.asarray(ranges, dtype="<f4")
        if block.shape != (len(ids), self.cfg.beams):
            raise ValueError(f"ranges must have shape ({len(ids)}, {self.cfg.beams}), got {block.shape}")
        fields = self._fields() | ({} if range_max is None else {"range_max": range_max})
        return ScanBatch(robot=ids, stamp=stamp, beams=self.cfg.beams, ranges=block.tobytes(), **fields)

    def _fields(self) -> dict[str, float]:
        c = self.cfg
        return {"angle_min": c.angle_min, "angle_increment": c.angle_increment, "range_min": c.range_min, "range_max": c.range_max}

    def period_ticks(self, odom_rate: float) -> int:
        """Odometry ticks between two scans: ``round(odom_rate / rate_hz)``, at least 1 (10 Hz, 5 Hz: 2)."""
        return max(1, round(odom_rate / self.cfg.rate_hz))


class _Mirror:
    """The reference's own pymunk space: the world's static shapes, and one circle per robot on a
    kinematic body in its own `pymunk.ShapeFilter` group (``robot + 1``), so that a query with that
    group skips the robot's own body. Built once per world space; the world's shapes stay as they are."""

    def __init__(self, source: pymunk.Space, n: int, radius: float) -> None:
        self.source, self.space = source, pymunk.Space()
        for shape in source.shapes:
            if shape.body.body_type == pymunk.Body.STATIC and isinstance(shape, pymunk.Poly):
                self.space.add(pymunk.Poly(self.space.static_body, shape.get_vertices()))
        self.bodies = []
        for i in range(n):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            circle = pymunk.Circle(body, radius)
            circle.filter = pymunk.ShapeFilter(group=i + 1)
            self.space.add(body, circle)
            self.bodies.append(body)
        self._placed: np.ndarray | None = None

    def place(self, poses: np.ndarray) -> None:
        if self._placed is not None and np.array_equal(poses, self._placed):
            return
        for body, (x, y, theta) in zip(self.bodies, poses):
            body.position, body.angle = (float(x), float(y)), float(theta)
            self.space.reindex_shapes_for_body(body)  # queries read the spatial index, not the body
        self._placed = poses.copy()
