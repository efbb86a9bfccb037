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

from hsi.config import WorldConfig

ROBOT, WALL, BOUNDARY = 1, 2, 3
set_velocity = pymunk.Body.velocity.fset
set_angular_velocity = pymunk.Body.angular_velocity.fset


@dataclass
class Metrics:
    robot_wall: int = 0
    robot_robot: int = 0
    boundary: int = 0
    actuator: int = 0  # commands clipped to the robot's limits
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
        L, W, t = cfg.arena.length, cfg.width, 0.2
        for box in ((-t, -t, L + t, 0), (-t, W, L + t, W + t), (-t, 0, 0, W), (L, 0, L + t, W)):
            self._box(space, *box, BOUNDARY)
        commands = self._commands

        self.bodies, self._impose = [], []
        for i, (x, y, theta) in enumerate(starts):
            body = pymunk.Body(1.0, pymunk.moment_for_circle(1.0, 0, cfg.robot.radius))
            body.position, body.angle = (float(x), float(y)), float(theta)

            # For a robot in contact, impose the unicycle's (v, omega) inside the velocity update:
            # setting body.velocity before space.step() fights the contact solver (tens of mm of
            # penetration). A free robot does not need it (see step()).
            def impose(b: pymunk.Body, _gravity, _damping, _dt, i=i) -> None:
                v, w = commands[i]
                c, s = b.rotation_vector
                set_velocity(b, (v * c, v * s))
                set_angular_velocity(b, w)

            shape = pymunk.Circle(body, cfg.robot.radius)
            shape.collision_type, shape.friction, shape.elasticity = ROBOT, 0.0, 0.0
            shape.robot = i
            space.add(body, shape)
            self.bodies.append(body)
            self._impose.append(impose)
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
        xs = np.full(self.n, s.start_x)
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
        return self.poses()

    def step(self, commands: np.ndarray) -> None:
        """One physics step of ``dt`` s; ``commands`` is ``(N, 2)`` of (v m/s, omega rad/s)."""
        if self.space is None:
            raise RuntimeError("call reset() before step()")
        commands = np.asarray(commands, dtype=float)
        if commands.shape != (self.n, 2):
            raise ValueError(f"commands must have shape ({self.n}, 2), got {commands.shape}")
        over = np.abs(commands) > self._limits + 1e-9
        self.metrics.actuator += int(over.any(axis=1).sum())
        np.clip(commands, -self._limits, self._limits, out=self._commands)
        # Free robots: set the velocity before the step (cheap, and what the default velocity
        # update keeps). Robots in contact: their velocity_func imposes it after the solver.
        for i in np.flatnonzero(self._contacts == 0):
            b = self.bodies[i]
            v, w = self._commands[i]
            c, s = b.rotation_vector
            set_velocity(b, (v * c, v * s))
            set_angular_velocity(b, w)
        self.space.step(self.dt)
        self.time += self.dt
        self._steps += 1
        if self._steps % self.cfg.clearance_every == 0:
            self.measure_clearance()
        for i in self._changed:  # contacts began or ended during the step
            self.bodies[i].velocity_func = self._impose[i] if self._contacts[i] > 0 else self._default_velocity
        self._changed.clear()

    def poses(self) -> np.ndarray:
        return np.array([(b.position.x, b.position.y, b.angle) for b in self.bodies]).reshape(-1, 3)

    def velocities(self) -> np.ndarray:
        """``(N, 2)`` measured (forward speed m/s, turn rate rad/s)."""
        out = np.empty((self.n, 2))
        for i, b in enumerate(self.bodies):
            out[i] = (b.velocity.x * math.cos(b.angle) + b.velocity.y * math.sin(b.angle), b.angular_velocity)
        return out

    def measure_clearance(self, poses: np.ndarray | None = None) -> float:
        """Minimum gap (m) between a robot's body and any wall, boundary or other robot; also
        folded into ``metrics.min_clearance``."""
        p = self.poses() if poses is None else poses
        r, xy = self.cfg.robot.radius, p[:, :2]
        gaps = [np.minimum.reduce([xy[:, 0], xy[:, 1], self.cfg.arena.length - xy[:, 0], self.cfg.width - xy[:, 1]])]
        if len(self.boxes):
            b = self.boxes
            dx = np.maximum.reduce([b[None, :, 0] - xy[:, None, 0], np.zeros((len(xy), len(b))), xy[:, None, 0] - b[None, :, 2]])
            dy = np.maximum.reduce([b[None, :, 1] - xy[:, None, 1], np.zeros((len(xy), len(b))), xy[:, None, 1] - b[None, :, 3]])
            gaps.append(np.hypot(dx, dy).min(axis=1))
        clearance = float(np.min(gaps)) - r
        if self.n > 1:
            clearance = min(clearance, _nearest_pair(xy) - 2 * r)
        self.metrics.min_clearance = min(self.metrics.min_clearance, clearance)
        return clearance

    def close(self) -> None:
        self.space, self.bodies = None, []


def _nearest_pair(xy: np.ndarray) -> float:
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
