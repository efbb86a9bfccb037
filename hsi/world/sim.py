"""A 2D pymunk world of differential-drive robots and static walls (Gymnasium-like surface).

``reset(seed=...)`` places the robots, ``step(commands)`` advances one physics step of ``dt``
seconds under a ``(N, 2)`` array of ``(v, omega)`` commands, ``poses()`` returns a copy of the
``(N, 3)`` array of ``(x, y, theta)``; ``close()`` frees the space. No asyncio, no transport.

Like the Robotarium simulator it counts, every step: robot-wall, robot-robot and boundary
contacts (a contact that begins is one collision), actuator-limit violations (commands beyond
the robot's limits are clipped and counted), and the minimum clearance between a robot's body
and anything else (every ``clearance_every`` steps: 1 for the testbeds; the big field measures
every 10th step, at the odometry rate, to keep 1000 robots at real time).

Units: metres, seconds, radians. The arena spans ``[0, length] x [0, width]``; robots travel
towards +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pymunk
from pymunk import batch

from hsi.config import WorldConfig
from hsi.world.grid import neighbours

ROBOT, WALL, BOUNDARY = 1, 2, 3
set_velocity = pymunk.Body.velocity.fset
set_angular_velocity = pymunk.Body.angular_velocity.fset
F = batch.BodyFields
POSE = F.BODY_ID | F.POSITION | F.ANGLE
MOTION = F.BODY_ID | F.ANGLE | F.VELOCITY | F.ANGULAR_VELOCITY
SPEEDS = F.VELOCITY | F.ANGULAR_VELOCITY
HEADING = F.BODY_ID | F.ANGLE


class _Batch:
    """Every robot's body fields in one call (`pymunk.batch`), as ``(N, k)`` arrays in robot order.

    pymunk iterates the space's bodies in its own order (the static body among them); the
    robots' rows are found by body id, and the order is checked at every read."""

    def __init__(self, space: pymunk.Space, bodies: list[pymunk.Body]) -> None:
        self.space, self._buf = space, batch.Buffer()
        self._robot_of = {b.id: i for i, b in enumerate(bodies)}
        self._ids: np.ndarray | None = None
        self.first = False  # the robots' rows are 0..N-1 (see read)
        self._layouts = {f: batch.get_body_layout(f) for f in (POSE, MOTION, SPEEDS, HEADING)}

    def read(self, fields: batch.BodyFields) -> tuple[np.ndarray, np.ndarray]:
        """``(records in pymunk's order, rows of the robots 0..N-1 in it)``."""
        self._buf.clear()
        batch.get_space_bodies(self.space, fields, self._buf)
        ids = np.frombuffer(self._buf.int_buf(), dtype=np.uintp)
        if self._ids is None or not np.array_equal(ids, self._ids):
            self._ids = ids.copy()
            rows = [(self._robot_of[int(b)], k) for k, b in enumerate(ids) if int(b) in self._robot_of]
            self._rows = np.array([k for _, k in sorted(rows)], dtype=np.intp)
            # the robots first, in order (pymunk's order as the bodies were added): rows are a slice
            self.first = np.array_equal(self._rows, np.arange(len(self._rows)))
        records = np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(len(ids), -1).copy()
        return records, self._rows

    def column(self, fields: batch.BodyFields, field: batch.BodyFields) -> int:
        return self._layouts[fields][field][0]

    def write(self, fields: batch.BodyFields, records: np.ndarray) -> None:
        out = batch.Buffer()
        out.set_float_buf(np.ascontiguousarray(records).reshape(-1))
        batch.set_space_bodies(self.space, fields, out)


@dataclass
class Metrics:
    robot_wall: int = 0
    robot_robot: int = 0
    boundary: int = 0
    actuator: int = 0  # commands clipped to the robot's limits
    non_finite: int = 0  # commands with NaN or an infinity, refused (the robot stopped for that step)
    min_clearance: float = math.inf  # m, body to nearest wall, boundary or robot body
    events: list[dict] = field(default_factory=list)  # one per collision, with time and who

    @property
    def collisions(self) -> int:
        return self.robot_wall + self.robot_robot + self.boundary


class World:
    def __init__(self, cfg: WorldConfig) -> None:
        self.cfg = cfg
        self.n = cfg.swarm.count
        self.dt = cfg.dt
        r = cfg.robot
        self._limits = np.array([r.max_v, r.max_omega])
        self._commands = np.zeros((self.n, 2))
        self.boxes = np.array(cfg.wall_boxes()).reshape(-1, 4)
        self._length, self._width = cfg.length, cfg.width
        self.space: pymunk.Space | None = None
        self.bodies: list[pymunk.Body] = []
        self.time = 0.0
        self.metrics = Metrics()

    # -- building -------------------------------------------------------------------------
    def _build(self, starts: np.ndarray) -> None:
        cfg, space = self.cfg, pymunk.Space()
        space.collision_slop = 0.001  # metres: the default 0.1 lets a robot sink 10 cm into a wall
        space.iterations = 20
        for x0, y0, x1, y1 in self.boxes:
            self._box(space, x0, y0, x1, y1, WALL)
        L, W, t = cfg.length, cfg.width, 0.2
        for box in ((-t, -t, L + t, 0), (-t, W, L + t, W + t), (-t, 0, 0, W), (L, 0, L + t, W)):
            self._box(space, *box, BOUNDARY)

        self.bodies, self._impose = [], {}
        moment, radius, added = pymunk.moment_for_circle(1.0, 0, cfg.robot.radius), cfg.robot.radius, []
        for i, (x, y, theta) in enumerate(starts.tolist()):
            body = pymunk.Body(1.0, moment)
            body.position, body.angle = (x, y), theta
            shape = pymunk.Circle(body, radius)  # (friction and elasticity 0, pymunk's defaults)
            shape.collision_type = ROBOT
            shape.robot = i
            added += (body, shape)
            self.bodies.append(body)
        space.add(*added)  # (in the same order as one by one: body, its shape, the next body...)
        self._batch = _Batch(space, self.bodies)
        self._contacts = np.zeros(self.n, dtype=int)  # touching shapes per robot
        self._default_velocity = self.bodies[0].velocity_func if self.bodies else None
        self._changed: set[int] = set()

        for kind, other in (("robot_wall", WALL), ("boundary", BOUNDARY), ("robot_robot", ROBOT)):
            space.on_collision(ROBOT, other, begin=self._contact, separate=self._separate, data=kind)
        self.space = space

    @staticmethod
    def _box(space: pymunk.Space, x0: float, y0: float, x1: float, y1: float, kind: int) -> None:
        shape = pymunk.Poly(space.static_body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
        shape.collision_type, shape.friction, shape.elasticity = kind, 0.0, 0.0
        space.add(shape)

    def _robots(self, arbiter: pymunk.Arbiter) -> list[int]:
        return sorted(s.robot for s in arbiter.shapes if hasattr(s, "robot"))

    def _contact(self, arbiter: pymunk.Arbiter, _space: pymunk.Space, kind: str) -> None:
        setattr(self.metrics, kind, getattr(self.metrics, kind) + 1)
        robots = self._robots(arbiter)
        for i in robots:
            self._contacts[i] += 1
            self._changed.add(i)
        points = arbiter.contact_point_set.points
        x, y = points[0].point_a if points else self.bodies[robots[0]].position
        self.metrics.events.append({"t": round(self.time, 4), "kind": kind, "robots": robots, "x": x, "y": y})

    def _separate(self, arbiter: pymunk.Arbiter, _space: pymunk.Space, _kind: str) -> None:
        for i in self._robots(arbiter):
            self._contacts[i] -= 1
            self._changed.add(i)

    # -- the surface ----------------------------------------------------------------------
    def start_poses(self, rng: np.random.Generator) -> np.ndarray:
        s = self.cfg.swarm
        ys = np.array([self.cfg.start_y(i) for i in range(self.n)])
        xs = np.array([self.cfg.start_x(i) for i in range(self.n)])
        if s.jitter > 0:
            xs = xs + rng.normal(0, s.jitter, self.n)
            ys = ys + rng.normal(0, s.jitter, self.n)
        return np.stack([xs, ys, np.zeros(self.n)], axis=1)

    def reset(self, *, seed: int | None = None) -> np.ndarray:
        """Place the robots on the start line (seeded jitter); returns their poses."""
        self.close()
        self.rng = np.random.default_rng(seed)
        self.time, self.metrics, self._steps = 0.0, Metrics(), 0
        self._commands[:] = 0.0
        self._build(self.start_poses(self.rng))
        self._pairs = _PairList()
        self._angle = None  # the robots' angles when known without reading them (see _step)
        # every body's speeds as written when all robots are free, the robots' rows in it, and the bodies' order it is for
        self._speeds, self._at, self._speeds_of = None, None, None
        return self.poses()

    def step(self, commands: np.ndarray, steps: int = 1) -> None:
        """``steps`` physics steps of ``dt`` s each, all under the same ``commands``, ``(N, 2)`` of
        (v m/s, omega rad/s): checked and clipped once, as ``steps`` calls of one step would."""
        if self.space is None:
            raise RuntimeError("call reset() before step()")
        commands = np.asarray(commands, dtype=float)
        if commands.shape != (self.n, 2):
            raise ValueError(f"commands must have shape ({self.n}, 2), got {commands.shape}")
        bad = ~np.isfinite(commands).all(axis=1)
        if bad.any():  # NaN would propagate into the pose and every clearance after it
            self.metrics.non_finite += int(bad.sum()) * steps
            commands = np.where(bad[:, None], 0.0, commands)
        over = np.abs(commands) > self._limits + 1e-9
        self.metrics.actuator += int(over.any(axis=1).sum()) * steps
        np.clip(commands, -self._limits, self._limits, out=self._commands)
        for _ in range(steps):
            self._step()

    def _step(self) -> None:
        # Free robots: set the velocity before the step (cheap, and what the default velocity
        # update keeps). Robots in contact keep theirs: their velocity_func imposes the command
        # after the solver. All in one batch write.
        every = self._set_free_velocities() if self.n else False
        self.space.step(self.dt)
        self.time += self.dt
        self._steps += 1
        if self._steps % self.cfg.clearance_every == 0:
            self.measure_clearance(pairs=self._pairs)
        # The angles now, known without asking pymunk when no robot touched anything before or
        # during the step: chipmunk turned each by (omega + its bias, 0 without a contact) * dt
        # (`tests/world/test_sim.py` checks it against pymunk's, step by step)
        self._angle = self._angle_in + (self._commands[:, 1] + 0.0) * self.dt if every and not self._changed else None
        for i in self._changed:  # contacts began or ended during the step
            self.bodies[i].velocity_func = self._imposing(i) if self._contacts[i] > 0 else self._default_velocity
        self._changed.clear()

    def _imposing(self, i: int):
        """Robot ``i``'s velocity function while in contact: it imposes the unicycle's ``(v, omega)``
        inside the velocity update (setting body.velocity before space.step() fights the contact
        solver: tens of mm of penetration). A free robot does not need it (see `_step`)."""
        if (impose := self._impose.get(i)) is None:
            commands = self._commands

            def impose(b: pymunk.Body, _gravity, _damping, _dt) -> None:
                v, w = commands[i]
                c, s = b.rotation_vector
                set_velocity(b, (v * c, v * s))
                set_angular_velocity(b, w)

            self._impose[i] = impose
        return impose

    def _set_free_velocities(self) -> bool:
        """Every free robot's speeds from its command and heading; True when every robot is free."""
        free = self._contacts == 0  # a free robot takes its command; a robot in contact keeps its speeds
        every = bool(free.all())
        col, layout = self._batch.column, self._batch._layouts[SPEEDS]
        vel, ang = layout[F.VELOCITY][0], layout[F.ANGULAR_VELOCITY][0]
        v, w = self._commands[:, 0], self._commands[:, 1]
        if every and self._angle is not None:  # (the angles are known: nothing to read)
            a = self._angle
        else:
            fields = HEADING if every else MOTION  # (all free, the usual tick: the speeds need not be read)
            rec, rows = self._batch.read(fields)
            at = slice(0, self.n) if self._batch.first else rows  # (the robots' rows: a slice, the usual order, or their indices)
            a = rec[at, col(fields, F.ANGLE)]
            if self._speeds_of is not self._batch._ids:  # (new for the bodies as pymunk orders them; the static body keeps 0)
                self._speeds, self._at, self._speeds_of = np.zeros((len(rec), layout.float_stride)), at, self._batch._ids
        self._angle_in = a
        # the body's rotation vector is (cos, sin) of its angle, from the C library's cos and sin;
        # numpy's are the same functions here (tests/world/test_sim.py checks it, bit for bit)
        c, s = np.cos(a), np.sin(a)
        if every:  # every robot's row written, into the same array each step
            out, at = self._speeds, self._at
            if isinstance(at, slice):
                np.multiply(v, c, out=out[at, vel])
                np.multiply(v, s, out=out[at, vel + 1])
                out[at, ang] = w
            else:
                out[at, vel], out[at, vel + 1], out[at, ang] = v * c, v * s, w
        else:
            out = np.zeros((len(rec), layout.float_stride))
            out[:, vel:vel + 2] = rec[:, col(MOTION, F.VELOCITY):col(MOTION, F.VELOCITY) + 2]
            out[:, ang] = rec[:, col(MOTION, F.ANGULAR_VELOCITY)]
            f = rows[free]
            out[f, vel], out[f, vel + 1], out[f, ang] = (v * c)[free], (v * s)[free], w[free]
        self._batch.write(SPEEDS, out)
        return every

    def poses(self) -> np.ndarray:
        """``(N, 3)`` of (x m, y m, theta rad), a copy."""
        if not self.n:
            return np.zeros((0, 3))
        rec, rows = self._batch.read(POSE)
        p, a = self._batch.column(POSE, F.POSITION), self._batch.column(POSE, F.ANGLE)
        return np.stack([rec[rows, p], rec[rows, p + 1], rec[rows, a]], axis=1)

    def velocities(self) -> np.ndarray:
        """``(N, 2)`` measured (forward speed m/s, turn rate rad/s)."""
        if not self.n:
            return np.zeros((0, 2))
        rec, rows = self._batch.read(MOTION)
        col = self._batch.column
        a = rec[rows, col(MOTION, F.ANGLE)]
        vx, vy = rec[rows, col(MOTION, F.VELOCITY)], rec[rows, col(MOTION, F.VELOCITY) + 1]
        forward = vx * np.cos(a) + vy * np.sin(a)
        return np.stack([forward, rec[rows, col(MOTION, F.ANGULAR_VELOCITY)]], axis=1)

    def measure_clearance(self, poses: np.ndarray | None = None, *, pairs: "_PairList | None" = None) -> float:
        """Minimum gap (m) between a robot's body and any wall, boundary or other robot; also
        folded into ``metrics.min_clearance``. ``pairs``: the world's own stepping keeps a list
        of the pairs that can be the nearest (the same value, far fewer pairs looked at)."""
        p = self.poses() if poses is None else poses
        r, xy = self.cfg.robot.radius, p[:, :2]
        gaps = [np.minimum.reduce([xy[:, 0], xy[:, 1], self._length - xy[:, 0], self._width - xy[:, 1]])]
        if len(self.boxes):
            b = self.boxes
            dx = np.maximum.reduce([b[None, :, 0] - xy[:, None, 0], np.zeros((len(xy), len(b))), xy[:, None, 0] - b[None, :, 2]])
            dy = np.maximum.reduce([b[None, :, 1] - xy[:, None, 1], np.zeros((len(xy), len(b))), xy[:, None, 1] - b[None, :, 3]])
            gaps.append(np.hypot(dx, dy).min(axis=1))
        clearance = float(np.min(gaps)) - r
        if self.n > 1:
            clearance = min(clearance, (pairs.nearest(xy) if pairs is not None else _nearest_pair(xy)) - 2 * r)
        self.metrics.min_clearance = min(self.metrics.min_clearance, clearance)
        return clearance

    def close(self) -> None:
        self.space, self.bodies = None, []


class _PairList:
    """The nearest pair of a swarm that moves a little between looks, from a list of candidate
    pairs (a Verlet list): built with every pair within ``h + SKIN`` of each other (``h`` the
    nearest pair's distance then), it still holds the nearest pair as long as the nearest of
    its pairs is within ``h + SKIN - 2 delta``, ``delta`` the most any robot has moved since,
    relative to the swarm's median motion (a pair's distance changes by at most twice that).
    Otherwise it is built again. The value is `_nearest_pair`'s, bit for bit (the same
    arithmetic on the same pair); the cost per look is the list's, some 4 pairs a robot."""

    SKIN = 0.1  # m

    def __init__(self) -> None:
        self.i = self.j = np.zeros(0, np.intp)
        self.at: np.ndarray | None = None  # (N, 2) where the robots were when it was built
        self.reach = 0.0  # m: every pair this close then is listed

    def nearest(self, xy: np.ndarray) -> float:
        if self.at is not None and len(self.at) == len(xy):
            moved = xy - self.at
            moved -= np.median(moved, axis=0)
            delta = float(np.sqrt((moved * moved).sum(axis=1)).max())
            best = self._listed(xy)
            if best <= self.reach - 2 * delta - 1e-9:  # (a hair for rounding)
                return best
        best = _nearest_pair(xy)
        if not math.isfinite(best) or best <= 0:
            self.at = None
            return best
        self.reach = best + self.SKIN
        rows, self.j = neighbours(xy[:, 0], xy[:, 1], np.arange(len(xy)), self.reach)
        keep = np.flatnonzero(rows < self.j)  # (each pair once)
        self.i, self.j, self.at = rows[keep], self.j[keep], xy.copy()
        return best

    def _listed(self, xy: np.ndarray) -> float:
        if not len(self.i):
            return math.inf
        d = xy[self.j] - xy[self.i]
        return float(np.sqrt((d * d).sum(axis=1)).min())


def _nearest_pair(xy: np.ndarray) -> float:
    """Smallest distance between two of the points (exact), from a grid: the nearest successor
    along either axis gives a bound ``h`` on it, and a pair closer than ``h`` lies in the same
    cell of an ``h`` grid or in two adjacent ones. Falls back to `_nearest_pair_sweep` when the
    grid would be degenerate (a few points very close together, or many in one cell)."""
    best = math.inf
    for axis in (0, 1):
        p = xy[np.argsort(xy[:, axis], kind="stable")]
        d = p[1:] - p[:-1]
        best = min(best, float(np.sqrt((d * d).sum(axis=1)).min()))
    lo = xy.min(axis=0)
    if best <= 0 or float((xy.max(axis=0) - lo).max()) / best > 1e6:
        return _nearest_pair_sweep(xy)
    cell = np.floor((xy - lo) / best).astype(np.int64)
    width = int(cell[:, 1].max()) + 3  # a row of cells, with room for the neighbours at -1 and +1
    key = cell[:, 0] * width + cell[:, 1] + 1
    order = np.argsort(key, kind="stable")
    key, p = key[order], xy[order]
    start = np.searchsorted(key, key, "left")
    most = int((np.searchsorted(key, key, "right") - start).max())
    if most > 32:
        return _nearest_pair_sweep(xy)
    here = np.arange(len(p))
    for dx, dy in ((0, 0), (0, 1), (1, -1), (1, 0), (1, 1)):  # each pair of cells once
        target = key + dx * width + dy
        first, last = np.searchsorted(key, target, "left"), np.searchsorted(key, target, "right")
        if dx == dy == 0:
            first = here + 1  # within a cell: each pair once
        for j in range(most):
            other = first + j
            ok = np.flatnonzero(other < last)
            if not len(ok):
                break
            d = p[other[ok]] - p[ok]
            best = min(best, float(np.sqrt((d * d).sum(axis=1)).min()))
    return best


def _nearest_pair_sweep(xy: np.ndarray) -> float:
    """Smallest distance between two of the points: sort along the wider axis and compare
    each point with its k-th successor for k = 1, 2, ... until even the closest k-th
    successors are farther apart along that axis than the best pair found (exact)."""
    axis = int(np.argmax(np.ptp(xy, axis=0)))
    p = xy[np.argsort(xy[:, axis], kind="stable")]
    best = math.inf
    for k in range(1, len(p)):
        d = p[k:] - p[:-k]
        if np.abs(d[:, axis]).min() >= best:
            break
        best = min(best, float(np.sqrt((d * d).sum(axis=1)).min()))
    return best
