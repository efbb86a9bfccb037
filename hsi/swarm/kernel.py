"""The vectorised agent kernel: `RobotAgent`'s decisions for N robots at once, as arrays.

Selected explicitly (``hsi run --agents vector``, ``hsi sweep --agents vector``) for big swarms in
simulation; every deployment runs one `RobotAgent` per robot (`hsi.swarm.agent`), the default
everywhere. Each robot still decides alone, from its own odometry and the operator's gestures:
the kernel holds one row per robot (grammar mode, armed time, spacing, cohesion step, pose,
waypoint path and index, staleness, plausibility gate) and applies the same grammar, cohesion,
waypoints, controller and gate to all rows in a few numpy operations instead of a Python call
per robot. Its odometry comes in one `OdomBatch` per tick and its commands go out in one
`CmdVelBatch` (``hsi/swarm/odom``, ``hsi/swarm/cmd_vel``); its states are every robot's own
`RobotState`, on the robot's own key, on the same changes.

Equal to `RobotAgent` robot by robot: ``tests/test_kernel.py`` feeds both the same recorded
inputs and compares every command and state bit for bit, and whole runs give the same summary.
Two things make that hold exactly: numpy's ``hypot`` may differ from ``math.hypot`` by an ulp,
so a distance within 1e-9 of the bound it is compared with is recomputed with ``math.hypot``
(`hypot_exact`); and everything else is the same floating-point operations in the same order
(``atan2``, ``sin``, ``cos`` from the same libm). Latency prediction (``predict_latency``) is
not in the kernel: it refuses a robot profile that asks for it.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from typing import Sequence

import numpy as np

from hsi.clock import Clock
from hsi.config import AgentParams
from hsi.messages import CmdVelBatch, GestureEvent, Mode, OdomBatch, RobotState
from hsi.swarm.agent import GestureIntake, fetch_log, replay
from hsi.swarm.plausible import Limits, Reason
from hsi.transport import Bus, Keys

log = logging.getLogger("hsi.kernel")

REASONS = tuple(Reason)
MODES = (Mode.STOPPED, Mode.ARMED, Mode.MOVING, Mode.DONE, Mode.STALE)  # codes 0..4
STOPPED, ARMED, MOVING, DONE, STALE = range(5)


def hypot_exact(dx: np.ndarray, dy: np.ndarray, near) -> np.ndarray:
    """``math.hypot`` elementwise, fast: numpy's ``hypot`` (which may differ from Python's by an
    ulp), redone with ``math.hypot`` wherever it lies within 1e-9 of ``near`` (an array or a
    scalar), the only place where an ulp can change a comparison with it."""
    d = np.hypot(dx, dy)
    for k in np.flatnonzero(np.abs(d - near) <= 1e-9):
        d[k] = math.hypot(float(dx[k]), float(dy[k]))
    return d


class GateArray:
    """`hsi.swarm.plausible.PlausibilityGate` for robots ``0..n-1`` at once: the same rules, in
    the same order, the same decisions (``tests/test_kernel.py``)."""

    def __init__(self, limits: Limits, n: int) -> None:
        self.limits = limits
        self.has_last = np.zeros(n, dtype=bool)
        self.last_x, self.last_y, self.last_stamp = np.zeros(n), np.zeros(n), np.zeros(n)
        self.refused = np.zeros((n, len(REASONS)), dtype=np.int64)  # per robot, per reason (REASONS order)

    @property
    def total_refused(self) -> np.ndarray:
        return self.refused.sum(axis=1)

    def check(self, rows: np.ndarray, x: np.ndarray, y: np.ndarray, stamp: np.ndarray, now: float) -> np.ndarray:
        """Per entry, the index in `REASONS` of why it is implausible, or -1. ``rows`` must not repeat."""
        lim = self.limits
        why = np.full(len(rows), -1, dtype=np.int64)

        def refuse(mask: np.ndarray, reason: Reason) -> None:
            why[(why < 0) & mask] = REASONS.index(reason)

        if lim.arena is not None:
            x0, x1, y0, y1 = lim.arena
            m = lim.arena_margin
            refuse(~((x0 - m <= x) & (x <= x1 + m) & (y0 - m <= y) & (y <= y1 + m)), Reason.OUTSIDE)
        refuse(stamp > now + lim.max_ahead_s, Reason.FUTURE)
        refuse(stamp < now - lim.max_age_s, Reason.OLD)
        judged = np.flatnonzero((why < 0) & self.has_last[rows])
        if len(judged):
            r = rows[judged]
            dt = stamp[judged] - self.last_stamp[r]
            bound = lim.max_speed * lim.speed_margin * dt + lim.jump_slack
            jump = hypot_exact(x[judged] - self.last_x[r], y[judged] - self.last_y[r], bound) > bound
            replay_ = dt <= 0
            why[judged[replay_]] = REASONS.index(Reason.REPLAY)
            why[judged[~replay_ & jump]] = REASONS.index(Reason.JUMP)
        return why

    def admit(self, rows: np.ndarray, x: np.ndarray, y: np.ndarray, stamp: np.ndarray, now: float) -> np.ndarray:
        """A mask of the plausible entries, each remembered as its robot's latest pose; the rest counted."""
        why = self.check(rows, x, y, stamp, now)
        ok = why < 0
        np.add.at(self.refused, (rows[~ok], why[~ok]), 1)
        a = rows[ok]
        self.has_last[a] = True
        self.last_x[a], self.last_y[a], self.last_stamp[a] = x[ok], y[ok], stamp[ok]
        return ok

    def refused_of(self, row: int) -> Counter[Reason]:
        """One robot's refusals by reason, as `PlausibilityGate.refused` counts them."""
        return Counter({r: int(c) for r, c in zip(REASONS, self.refused[row]) if c})


class SwarmKernel:
    """The decision logic of many robots, one row each. Feed it gestures and odometry batches;
    it answers commands. No I/O, like `RobotAgent`, whose methods it mirrors on arrays."""

    def __init__(self, params: Sequence[AgentParams], limits: Limits | None = None) -> None:
        if not params:
            raise ValueError("the kernel needs at least one robot")
        p = params[0]
        shared = ("count", "centre_y", "y_offset", "min_spacing", "max_spacing", "controller")
        for q in params:
            if any(getattr(q, f) != getattr(p, f) for f in shared):
                raise ValueError(f"robot {q.robot}: every robot of one kernel must share {', '.join(shared)}")
        c = p.controller
        if c.predict_latency:
            raise ValueError("the vector kernel does not predict latency (predict_latency): use --agents coroutine")
        self.c, self.m = c, c.waypoints
        self.centre_y, self.y_offset = p.centre_y, p.y_offset
        self.lo, self.hi = p.min_spacing, max(p.max_spacing, p.min_spacing)
        self.v = max(-c.max_v, min(c.max_v, c.v0))  # `hsi.swarm.controller.unicycle`'s speed
        self.robots = np.array([q.robot for q in params], dtype=np.int64)
        if len(set(self.robots.tolist())) != len(params):
            raise ValueError("a robot id appears twice")
        self.row_of = np.full(int(self.robots.max()) + 1, -1, dtype=np.int64)
        self.row_of[self.robots] = np.arange(len(params))
        self.n = n = len(params)
        self.rank = np.array([q.rank for q in params])
        self.start_x = np.array([q.own_start_x for q in params])
        self.goal_x = np.array([q.own_goal_x for q in params])
        self.gate = GateArray(limits or Limits(arena=None, max_speed=c.max_v), n)
        self.mode = np.zeros(n, dtype=np.int8)  # the grammar's: STOPPED, ARMED or MOVING
        self.armed_at = np.full(n, np.nan)  # nan: None
        self.spacing = np.array([q.spacing for q in params])
        self.cohesion_step = np.zeros(n, dtype=np.int64)
        self.has_pose = np.zeros(n, dtype=bool)
        self.x, self.y, self.theta = np.zeros(n), np.zeros(n), np.zeros(n)
        self.odom_stamp = np.full(n, np.nan)  # nan: None
        self.path_x0, self.path_dx, self.path_y = np.zeros(n), np.zeros(n), np.zeros(n)  # point k: (x0 + k dx, y)
        self.index = np.zeros(n, dtype=np.int64)
        self.planned_from_pose = np.zeros(n, dtype=bool)
        self.stale = np.zeros(n, dtype=bool)
        self.cause = np.full(n, "start", dtype=object)
        self._plan(np.arange(n), self.start_x)

    # -- decisions (each mirrors the `RobotAgent` method of the same name) ---------------------
    @property
    def done(self) -> np.ndarray:
        return self.index > self.m  # past the last of the M + 1 waypoints

    @property
    def modes(self) -> np.ndarray:
        """`RobotAgent.mode` per row, as codes into `MODES`."""
        return np.where(self.done, DONE, np.where(self.stale, STALE, self.mode))

    def _plan(self, rows: np.ndarray, x_from: np.ndarray) -> None:
        y_n = self.centre_y + self.rank[rows] * self.spacing[rows]  # `cohesion.lateral_target`
        self.path_x0[rows], self.path_y[rows] = x_from, y_n
        self.path_dx[rows] = (self.goal_x[rows] - x_from) / self.m  # `waypoints.waypoints`
        self.index[rows] = 0

    def on_gesture(self, gesture: str, now: float) -> np.ndarray:
        """Apply one gesture event to every robot not done; the mask of rows whose state changed
        (an action taken, as `RobotAgent.on_gesture` returns True)."""
        active, mode = ~self.done, self.mode
        if gesture == "Palm":
            act = active & (mode == MOVING)
            mode[active], self.armed_at[active] = STOPPED, np.nan
        elif gesture == "Peace":
            act = active & (mode != MOVING)
            mode[act], self.armed_at[act] = MOVING, np.nan
        elif gesture == "Fist":
            act = active & (mode != MOVING)
            mode[act], self.armed_at[act] = ARMED, now
        elif gesture in ("C", "L"):
            act = active & (mode == ARMED)
            mode[act], self.armed_at[act] = STOPPED, np.nan
            self._cohesion(np.flatnonzero(act), closer=gesture == "C")
        else:
            act = np.zeros(self.n, dtype=bool)
        self.cause[act] = gesture
        return act

    def _cohesion(self, rows: np.ndarray, closer: bool) -> None:
        before = self.spacing[rows]
        after = np.minimum(np.maximum(before - self.y_offset if closer else before + self.y_offset, self.lo), self.hi)
        self.spacing[rows] = after
        moved = rows[after != before]
        self.cohesion_step[moved] += 1 if closer else -1
        self._plan(moved, np.where(self.has_pose[moved], self.x[moved], self.start_x[moved]))

    def on_tick(self, now: float) -> np.ndarray:
        """Time passing: armed behaviours may expire, odometry may go stale; the changed rows."""
        expired = (self.mode == ARMED) & (now - self.armed_at > self.c.arm_timeout_s)  # (nan: never)
        self.mode[expired], self.armed_at[expired] = STOPPED, np.nan
        self.cause[expired] = "timeout"
        stale = np.isnan(self.odom_stamp) | (now - self.odom_stamp > self.c.stale_odom_s)
        flip = (stale != self.stale) & self.has_pose
        self.stale[flip] = stale[flip]
        self.cause[flip] = np.where(stale[flip], "odom stale", "odom back")
        return expired | flip

    def on_odom(self, rows: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray, stamp: np.ndarray,
                now: float) -> tuple[np.ndarray, np.ndarray]:
        """New (admitted) odometry for ``rows`` (no repeats): their (v, omega) commands."""
        self.x[rows], self.y[rows], self.theta[rows], self.odom_stamp[rows] = x, y, theta, stamp
        self.has_pose[rows] = True
        first = rows[~self.planned_from_pose[rows]]
        self.planned_from_pose[first] = True
        first = first[~self.done[first]]
        self._plan(first, self.x[first])
        return self._command(rows)

    def _command(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v, omega = np.zeros(len(rows)), np.zeros(len(rows))
        go = np.flatnonzero((self.mode[rows] == MOVING) & ~self.done[rows])  # entries of rows
        r = rows[go]
        pending, radius = r, self.c.accept_radius  # `waypoints.advance`
        while len(pending):
            pending = pending[self.index[pending] <= self.m]
            tx = self.path_x0[pending] + self.index[pending] * self.path_dx[pending]
            near = hypot_exact(tx - self.x[pending], self.path_y[pending] - self.y[pending], radius) <= radius
            pending = pending[near]
            self.index[pending] += 1
        arrived = self.index[r] > self.m
        self.cause[r[arrived]] = "goal"
        go, r = go[~arrived], r[~arrived]
        tx, ty = self.path_x0[r] + self.index[r] * self.path_dx[r], self.path_y[r]
        a = np.arctan2(ty - self.y[r], tx - self.x[r]) - self.theta[r]  # `controller.unicycle`
        error = np.arctan2(np.sin(a), np.cos(a))  # `geometry.wrap`
        v[go] = self.v * np.maximum(np.cos(error), 0.0) if self.c.slow_turns else self.v
        omega[go] = np.maximum(-self.c.max_omega, np.minimum(self.c.max_omega, self.c.kp * error))
        return v, omega

    def state(self, row: int, stamp: float) -> RobotState:
        """`RobotAgent.state` of one row."""
        k = int(self.index[row])
        mode = Mode.DONE if k > self.m else Mode.STALE if self.stale[row] else MODES[int(self.mode[row])]
        k = min(k, self.m)
        x, y = (float(self.x[row]), float(self.y[row])) if self.has_pose[row] else (float(self.start_x[row]), float(self.path_y[row]))
        armed_at = self.armed_at[row]
        return RobotState(
            robot=int(self.robots[row]), stamp=stamp, mode=mode, cohesion_step=int(self.cohesion_step[row]),
            spacing=float(self.spacing[row]), waypoint=k, x=x, y=y, cause=self.cause[row],
            target=(float(self.path_x0[row] + k * self.path_dx[row]), float(self.path_y[row])),
            expires=float(armed_at + self.c.arm_timeout_s) if mode is Mode.ARMED and not np.isnan(armed_at) else None,
            rejected_odom=int(self.gate.refused[row].sum()),
        )


class _Published:
    """What each row last published, for `RobotAgent`'s rule: on every change of mode, cohesion
    step or spacing; a new refusal count at most once a second."""

    def __init__(self, n: int) -> None:
        self.mode = np.full(n, -1, dtype=np.int64)
        self.step = np.zeros(n, dtype=np.int64)
        self.spacing = np.full(n, np.nan)
        self.refused = np.zeros(n, dtype=np.int64)
        self.at = np.full(n, -np.inf)

    def due(self, k: SwarmKernel, now: float) -> np.ndarray:
        refused, modes = k.gate.total_refused, k.modes
        changed = (modes != self.mode) | (k.cohesion_step != self.step) | (k.spacing != self.spacing)
        rows = np.flatnonzero(changed | ((refused != self.refused) & (now - self.at >= 1.0)))
        self.mode[rows], self.step[rows], self.spacing[rows] = modes[rows], k.cohesion_step[rows], k.spacing[rows]
        self.refused[rows], self.at[rows] = refused[rows], now
        return rows


class _Commands:
    """The entries of one `CmdVelBatch`, in the order they were decided."""

    def __init__(self) -> None:
        self.parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def add(self, robots: np.ndarray, stamp, v, omega) -> None:
        if len(robots):
            self.parts.append((robots, np.broadcast_to(stamp, robots.shape), np.broadcast_to(v, robots.shape),
                               np.broadcast_to(omega, robots.shape)))

    def message(self) -> CmdVelBatch | None:
        if not self.parts:
            return None
        r, s, v, w = (np.concatenate(c) for c in zip(*self.parts))
        return CmdVelBatch.model_construct(robot=r.tolist(), stamp=s.tolist(), v=v.tolist(), omega=w.tolist())


def by_occurrence(rows: np.ndarray) -> list[np.ndarray]:
    """Entry indices of ``rows`` in groups with no row twice: first occurrences, then second ones..."""
    if len(np.unique(rows)) == len(rows):
        return [np.arange(len(rows))]
    seen: Counter[int] = Counter()
    nth = np.array([seen.update((r,)) or seen[r] - 1 for r in rows.tolist()])
    return [np.flatnonzero(nth == j) for j in range(int(nth.max()) + 1)]


async def run_kernel(bus: Bus, keys: Keys, params: Sequence[AgentParams], clock: Clock, *,
                     join_timeout_s: float = 1.0, limits: Limits | None = None) -> None:
    """The kernel's coroutine, until cancelled: `hsi.swarm.agent.run_agent` for every robot of
    ``params`` at once, on one bus. Each robot declares its own presence and serves its own
    state; the kernel hears gestures, the e-stop and odometry batches, and answers each batch
    with one batch of commands."""
    k = SwarmKernel(params, limits)
    for row, robot in enumerate(k.robots.tolist()):
        bus.declare_presence(keys.alive("robot", robot))
        bus.serve(keys.state(robot), lambda row=row: k.state(row, clock.now()).encode())
    inbox = bus.subscribe({keys.gesture: GestureEvent, keys.estop: GestureEvent, keys.odom_batch: OdomBatch}, maxsize=4096)
    applied = await fetch_log(bus, keys, join_timeout_s, -1)
    replay(k, applied)
    if len(applied):
        log.info("kernel of %d robots joined late: replayed the gesture log", k.n)
        k.cause[:] = "joined"
    intake = GestureIntake(bus, keys, clock, applied, join_timeout_s, -1)
    published, warned = _Published(k.n), 0

    def publish_states() -> None:
        now = clock.now()
        for row in published.due(k, now).tolist():
            bus.put(keys.state(int(k.robots[row])), k.state(row, now))

    def tick(commands: _Commands) -> None:
        now = clock.now()
        stop = np.flatnonzero(k.on_tick(now) & k.stale)  # (also when only junk arrives)
        commands.add(k.robots[stop], now, 0.0, 0.0)
        if (msg := commands.message()) is not None:
            bus.put(keys.cmd_vel_batch, msg)
        publish_states()

    try:
        publish_states()
        while True:
            commands = _Commands()
            try:
                key, msg = await inbox.get(timeout_s=k.c.stale_odom_s / 2)
            except TimeoutError:  # nothing heard for a while: maybe odometry went stale
                tick(commands)
                continue
            now = clock.now()
            if key == keys.estop:  # whatever it says: stop, as Palm does
                k.on_gesture("Palm", now)
                k.cause[:] = "estop"
            elif isinstance(msg, GestureEvent):
                if (events := await intake.take(msg)) is None:
                    continue  # replayed already, or a repeat
                for event in events:
                    k.on_gesture(event.gesture, clock.now())
            else:
                ids = np.asarray(msg.robot, dtype=np.int64)
                known = ids < len(k.row_of)
                known[known] = k.row_of[ids[known]] >= 0
                if not known.all():
                    bus.stats.invalid[key] += int((~known).sum())  # odometry of robots this kernel does not run
                rows = np.where(known, k.row_of[np.minimum(ids, len(k.row_of) - 1)], -1)
                cols = [np.asarray(c, dtype=float) for c in (msg.x, msg.y, msg.theta)]
                stamp = np.full(len(ids), msg.stamp)
                for group in by_occurrence(rows[known]):
                    e = np.flatnonzero(known)[group]
                    r = rows[e]
                    ok = k.gate.admit(r, cols[0][e], cols[1][e], stamp[e], now)
                    if not ok.all() and (total := int(k.gate.refused.sum())) and (warned == 0 or total // 1000 > warned // 1000):
                        log.warning("kernel: refused implausible odometry, %d so far", total)
                        warned = total
                    e, r = e[ok], r[ok]
                    v, omega = k.on_odom(r, cols[0][e], cols[1][e], cols[2][e], stamp[e], now)
                    commands.add(k.robots[r], stamp[e], v, omega)
            tick(commands)
    finally:
        inbox.close()
