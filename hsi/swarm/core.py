"""The swarm's decisions, written once: N robots as arrays, one row per robot; one robot is N = 1.

Each robot decides alone, from its own odometry and the operator's gestures; a row holds what
one robot knows (grammar mode, sequence begun and armed time, the plan: direction of travel,
formation, its place and spacing, cohesion step, pose and its stamp, waypoint path and index,
what it last published) and every rule is one function over the rows: the grammar
(`hsi.swarm.grammar`, the machine of a grammar file), cohesion (`hsi.swarm.cohesion`), the other
behaviours (`hsi.swarm.behaviours`: turn, speed, formation, return, hold), waypoints and their
advance (`hsi.swarm.waypoints`), the heading controller (`hsi.swarm.controller`), the latency
prediction (`hsi.swarm.predict`, row by row) and the publish-on-change rule, here; what keeps a
robot safe is the core's `SafetyRows` (`hsi.swarm.safety`): the plausibility gate on its odometry
(`hsi.swarm.plausible`), the watchdog on stale odometry and scans, the safety filter on its own
laser scan. No I/O, no clock of its own, no torch, no world.

Its inputs, each a method: a gesture of the grammar (`on_gesture`: from the operator's
recogniser, or the swarm's agreement with onboard perception), the emergency stop and the
console's Resume (`on_estop`, `on_resume`: not gestures; they stop and restart every robot
whatever gestures the grammar names), time (`on_tick`), odometry (`on_odom`, or `on_odom_batch`
for a batch that may name a robot twice), laser scans (`on_scan`). It answers commands, the rows
to be sent a stop now (a stale robot, the e-stop), and, asked (`due`), which states to publish.
No gesture's name is written here: the grammar file names them.

The rows are row values (`hsi.swarm.rows`): numpy arrays of N entries (`MANY`) or, for one
robot, plain numbers (`ONE`), so that one robot does not pay a numpy call per operation; every
rule is written once against the few operations the two provide. Every input and output is a
row value: odometry comes for the rows of a mask, ``fresh``; the decisions say which rows
changed, as a mask too. A row's scan is the one thing wider than a number: one robot's beams as
a 1-D array, N robots' as ``(N, beams)`` (`Rows.beam`, `Rows.row_min`).

Two thin drivers feed it, and only they touch the bus: `hsi.swarm.agent.run_agent`, one robot's
process on its own keys (a core of `ONE`), and `hsi.swarm.kernel.run_kernel`, every robot of a
simulation on the batch keys (a core of `MANY`). The latency prediction is per row, in Python:
with ``predict_latency`` the kernel pays one call per moving robot and tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hsi import lattice
from hsi.config import AgentParams
from hsi.messages import Mode, RobotState
from hsi.grammar_file import Formation, Speed, Turn
from hsi.swarm import behaviours, cohesion, grammar
from hsi.swarm.consensus import digest
from hsi.swarm.controller import unicycle
from hsi.swarm.grammar import MOVING, STOPPED, Action
from hsi.swarm.plausible import Limits
from hsi.swarm.predict import CommandHistory
from hsi.swarm.rows import MANY, Rows, per_entry
from hsi.swarm.safety import SafetyRows
from hsi.swarm.waypoints import advance, point, step

MODES = (*grammar.GRAMMAR_MODES, Mode.DONE, Mode.STALE)
"""A row's published mode by code: the grammar's three, then DONE and STALE."""
DONE, STALE = 3, 4
WAYS = ("straight", "along", "across")
SHARED = ("count", "centre_y", "y_offset", "min_spacing", "max_spacing", "controller", "grammar")
"""What every robot of one core shares (their places differ)."""


class SwarmCore:
    """The decisions of ``len(params)`` robots, one row each (row ``i``: ``params[i]``), held as
    ``xp`` says (`hsi.swarm.rows`: `MANY`, arrays, or `ONE`, one robot's numbers). Feed it
    gestures, time and odometry; it answers commands and says which states changed. Every
    input and output is a row value: odometry comes for the rows of ``fresh``."""

    def __init__(self, params: Sequence[AgentParams], limits: Limits | None = None, xp: Rows = MANY) -> None:
        if not params:
            raise ValueError("the core needs at least one robot")
        p = params[0]
        for q in params:
            if any(getattr(q, f) != getattr(p, f) for f in SHARED):
                raise ValueError(f"robot {q.robot}: every robot of one core must share {', '.join(SHARED)}")
        robots = [q.robot for q in params]
        if len(set(robots)) != len(params):
            raise ValueError("a robot id appears twice")
        self.xp = xp
        self.n = n = len(params)
        self.count = p.count
        self.robots = np.array(robots, dtype=np.int64)
        c = self.c = p.controller
        self.m = c.waypoints
        self.centre_y, self.y_offset, self.lo = p.centre_y, p.y_offset, p.min_spacing
        self.hi = xp.full(n, p.max_spacing)  # the spacing bound: the formation's width in the arena (changes with its shape)
        self.room = p.max_spacing * lattice.reach(p.count, p.formation, p.columns)  # m from the centre line the bound keeps
        self.control = unicycle(c.v0, c.kp, c.max_v, c.max_omega, c.slow_turns, xp)
        self._v0 = max(-c.max_v, min(c.max_v, c.v0))
        self.machine = grammar.Machine(p.grammar)
        self.digest = p.grammar.digest
        # each robot's place, from its id, the swarm's size and the shape
        self.rank = xp.of([float(q.rank) for q in params])
        self.start_x = xp.of([q.own_start_x for q in params])
        self.start_y = cohesion.lateral_target(self.rank, self.centre_y, xp.of([q.spacing for q in params]))
        self.goal_x = xp.of([q.own_goal_x for q in params])  # (along the direction of travel: the goal's u)
        # the swarm's plan (`hsi.swarm.behaviours`): the direction of travel, the centre line and the
        # back row's end of the leg in its frame, the formation's depth and this robot's place in it
        self.psi, self.cos, self.sin = xp.full(n, 0.0), xp.full(n, 1.0), xp.full(n, 0.0)
        self.centre_w = xp.full(n, p.centre_y)
        self.end_u = xp.of([q.goal_x for q in params])
        self.ahead = xp.of([q.place.rows_ahead_of_back * q.row_spacing for q in params])  # m ahead of the back row
        self.depth = xp.of([lattice.depth_rows(p.count, q.formation, q.columns) * q.row_spacing for q in params])
        self.shape = xp.of([lattice.SHAPES.index(q.formation) for q in params], np.int8)
        self.columns = xp.of([q.columns or 0 for q in params], np.int64)  # (0: the default)
        self.pitch = xp.of([q.row_spacing for q in params])  # m between rows
        self.slot = xp.of([q.robot for q in params], np.int64)  # which place of the formation it holds (`hsi.lattice.place`)
        self._place_cache: dict = {}
        self.home = (p.start_x, p.centre_y)  # the back row's centre on the start line (world)
        # where the plan has the back row's centre (`hsi.swarm.behaviours`: the same in every robot), and since when
        self.lead_u, self.lead_t = xp.full(n, p.start_x), float("nan")
        self.speed = None  # m/s, each row's forward speed once a speed rule came (else the controller's v0)
        self.via, self.via_x, self.via_y = xp.full(n, False, bool), xp.full(n, 0.0), xp.full(n, 0.0)  # a point on the way to the path first
        self.revision = xp.full(n, 0, np.int64)  # plans changed by a behaviour other than cohesion (a state to publish)
        # the gate, the watchdog and the safety filter (no arena given: the robot's speed and the stamps are still checked)
        self.safety = SafetyRows(c, limits or Limits(arena=None, max_speed=c.max_v), n, xp)
        self.mode, self.armed_at = xp.full(n, STOPPED, np.int8), xp.full(n, float("nan"))
        self.node = xp.full(n, 0, np.int64)  # where in the grammar's tree of sequences (0: none begun)
        self.spacing = xp.of([q.spacing for q in params])
        self.cohesion_step = xp.full(n, 0, np.int64)
        self.has_pose = xp.full(n, False, bool)
        self.x, self.y, self.theta = xp.full(n, 0.0), xp.full(n, 0.0), xp.full(n, 0.0)
        self.odom_stamp = xp.full(n, float("nan"))  # nan: none yet
        self.path_x, self.path_dx, self.path_y = xp.full(n, 0.0), xp.full(n, 0.0), xp.full(n, 0.0)  # `waypoints`: (x_i, x_offset, y_n)
        self.path_dy = xp.full(n, 0.0)  # (and y's step: 0 on the paper's direction of travel)
        self.index = xp.full(n, 0, np.int64)
        self.planned_from_pose = xp.full(n, False, bool)  # replanned from the first odometry: a restarted robot is not at the start
        self.cause = xp.full(n, "start", object)
        # `hsi.swarm.predict`, per row: the controller steers from the predicted pose with predict_latency,
        # the safety filter judges it whenever it is on
        self.sent = [CommandHistory() for _ in range(n)] if c.predict_latency or c.safety.enabled else None
        # what each row last published (`due`): mode code, cohesion step, spacing, refusals, interventions, when
        self.pub_interventions = xp.full(n, 0, np.int64)
        self.pub_mode = xp.full(n, -1, np.int64)
        self.pub_node = xp.full(n, 0, np.int64)
        self.pub_revision = xp.full(n, 0, np.int64)
        self.pub_step = xp.full(n, 0, np.int64)
        self.pub_spacing = xp.full(n, float("nan"))
        self.pub_refused = xp.full(n, 0, np.int64)
        self.pub_at = xp.full(n, -float("inf"))
        self.applied: list[str] = []  # the commands every row was given, in order (all rows hear the same)
        self._plan(True, self.start_x)

    # -- what a row is ----------------------------------------------------------------------
    @property
    def done(self):
        return self.index > self.m  # past the last of the M + 1 waypoints

    @property
    def modes(self):
        """Each row's mode, as codes into `MODES`: DONE over STALE over the grammar's."""
        xp = self.xp
        return xp.where(self.index > self.m, DONE, xp.where(self.safety.stale, STALE, self.mode))

    def _plan(self, rows, u_from) -> None:
        """New waypoints for ``rows`` (a row mask), from ``u_from`` (along the direction of travel)
        to the goal, in the robot's lane (`hsi.swarm.behaviours`; the direction of the paper, +x:
        from ``x = u_from`` to the goal at the lateral target, exactly)."""
        where = self.xp.where
        w = cohesion.lateral_target(self.rank, self.centre_w, self.spacing)
        du = step(u_from, self.goal_x, self.m)
        c, s = self.cos, self.sin
        self.path_x, self.path_dx = where(rows, u_from * c - w * s, self.path_x), where(rows, du * c, self.path_dx)
        self.path_y, self.path_dy = where(rows, u_from * s + w * c, self.path_y), where(rows, du * s, self.path_dy)
        self.index = where(rows, 0, self.index)

    def _along(self):
        """Each row's ``u``, where it is (or, with no odometry yet, where it started) along the direction of travel."""
        xp = self.xp
        return xp.where(self.has_pose, self.x * self.cos + self.y * self.sin, self.start_x * self.cos + self.start_y * self.sin)

    def note(self, cause: str) -> None:
        """``cause`` is why every row's state is what it is now (a late joiner's replay, a grammar
        refused by the operator's), as its next state says."""
        self._say(self.xp.full(self.n, True, bool), cause)

    def _say(self, rows, cause: str) -> None:
        """``cause`` is why the state of ``rows`` changed."""
        if self.xp.any(rows):
            self.cause = self.xp.where(rows, cause, self.cause)

    # -- the decisions ----------------------------------------------------------------------
    def on_gesture(self, gesture: str, now: float):
        """Apply one gesture event to every robot not done: the rows whose state changed (they
        took an action of the grammar; a completed rule's behaviour is applied). It is one of
        the rows' command sequence (`applied`)."""
        xp = self.xp
        self.applied.append(gesture)
        self._lead(now)
        self.mode, self.node, self.armed_at, acted, action, rule = grammar.on_gesture(
            self.machine, self.mode, self.node, self.armed_at, xp.not_(self.done), gesture, now, xp)
        if action is Action.SEQUENCE and xp.any(acted):  # (else ``rule`` is -1 for all)
            for k in xp.distinct(rule, acted & (rule >= 0)):
                self._apply(k, acted & (rule == k))
        self._say(acted, gesture)
        return acted

    def on_estop(self, now: float):
        """The emergency stop (``hsi/estop``): every robot not done stops, as the grammar's stop
        gesture stops it, whatever gesture that is, and whatever perception brought it; no
        command of the sequence (`applied`). The rows to be sent a stop now: every one (a robot
        is not left to its last command until its next odometry)."""
        xp = self.xp
        self._lead(now)
        self.mode, self.node, self.armed_at, _ = grammar.stop(self.mode, self.node, self.armed_at, xp.not_(self.done), xp)
        self.note("estop")
        return xp.full(self.n, True, bool)

    def on_resume(self, now: float):
        """The console's Resume (``hsi/resume``): every robot not done that is not moving goes,
        as the grammar's resume gesture makes it go, whatever gesture that is; no command of the
        sequence. The rows that went."""
        xp = self.xp
        self._lead(now)
        self.mode, self.node, self.armed_at, acted = grammar.resume(self.mode, self.node, self.armed_at, xp.not_(self.done), xp)
        self._say(acted, "resume")
        return acted

    def _lead(self, now: float) -> None:
        """The plan's back row moved on to ``now``: at the robot's speed while it moved, to the leg's end."""
        xp = self.xp
        v = self.speed if self.speed is not None else self._v0
        ahead = xp.minimum(self.lead_u + v * (now - self.lead_t), self.end_u)
        self.lead_u = xp.where((self.mode == MOVING) & (ahead > self.lead_u), ahead, self.lead_u)  # (nan: the first gesture)
        self.lead_t = now

    def _apply(self, k: int, rows) -> None:
        """Rule ``k`` of the grammar, completed by ``rows``: its behaviour."""
        xp = self.xp
        action = self.machine.action(k)
        if action in (Action.CLOSER, Action.FARTHER):
            before = self.spacing
            self.spacing = xp.where(rows, cohesion.next_spacing(before, action, self.y_offset, self.lo, self.hi, xp), before)
            moved = rows & (self.spacing != before)  # a clamped step is no step
            self.cohesion_step = self.cohesion_step + moved * (1 if action is Action.CLOSER else -1)
            self._plan(moved, self._along())
        elif action is Action.HOLD:
            self.mode = xp.where(rows, STOPPED, self.mode)
        elif action is Action.SPEED:
            c, rule = self.c, self.machine.rules[k]
            assert isinstance(rule, Speed)
            speed = self.speed if self.speed is not None else xp.full(self.n, max(-c.max_v, min(c.max_v, c.v0)))
            self.speed = xp.where(rows, behaviours.faster(speed, rule.factor, c.max_v, xp), speed)
            self.revision = self.revision + rows
        else:
            self._replan(action, self.machine.rules[k], rows)

    def _replan(self, action: Action, rule, rows) -> None:
        """A turn, a new formation or the return (`hsi.swarm.behaviours`): the plan of ``rows``
        changed about the planned centre each knows, each robot in the place it takes in the new
        formation (`behaviours.assign`), its path from there."""
        xp = self.xp
        where, get = xp.where, xp.get
        u_c = self.lead_u + self.depth / 2  # the planned centre
        psi, w_c, end_u, depth = self.psi, self.centre_w, self.end_u, self.depth
        if action is Action.TURN:
            assert isinstance(rule, Turn)
            psi, w_c, end_u, u_c = behaviours.turned(u_c, w_c, end_u, depth, self.cos, self.sin, psi, math.radians(rule.angle_deg), xp)
        elif action is Action.RETURN:
            psi, w_c, end_u, u_c = behaviours.homeward(u_c, w_c, self.cos, self.sin, psi, self.home[0] + depth / 2, self.home[1], depth, xp)
        # the rows of one core share their formation (they took the same commands): the first one's, per angle turned
        ways = 0 * self.slot  # (per row: `behaviours.assign`'s way to its place)
        quarters = np.round(xp.where(rows, (psi - self.psi) / (math.pi / 2), 0.0), 3)  # turned, in quarter turns to a thousandth:
        for q in xp.distinct(quarters, rows):  # (every robot draws the same places; a right angle is exact)
            group = rows & (quarters == q)
            r0 = xp.each(group)[0]
            shape, columns = lattice.SHAPES[int(get(self.shape, r0))], int(get(self.columns, r0)) or None
            spacing, pitch, hi = float(get(self.spacing, r0)), float(get(self.pitch, r0)), float(get(self.hi, r0))
            new_shape, new_columns, new_spacing, new_pitch = shape, columns, spacing, pitch
            if action is Action.FORMATION:
                assert isinstance(rule, Formation)
                new_shape, new_columns = rule.shape, rule.columns
                reach = lattice.reach(self.count, new_shape, new_columns)
                hi = self.room / reach if reach > 0 else math.inf
                new_spacing = min(max(spacing, self.lo), max(hi, self.lo))
                new_pitch = lattice.pitch(new_shape, new_spacing)
            old, new = self._places(shape, columns), self._places(new_shape, new_columns)
            pi, way = behaviours.assign(behaviours.places(*old[:3], spacing, pitch), behaviours.places(*new[:3], new_spacing, new_pitch),
                                        new[3], float(q) * (math.pi / 2))
            slot = xp.take(pi, self.slot)
            new_depth = new[2] * new_pitch
            ways = where(group, WAYS.index(way), ways)
            self.slot = where(group, slot, self.slot)
            self.rank = where(group, xp.take(new[0], slot), self.rank)
            self.ahead = where(group, xp.take(new[1], slot) * new_pitch, self.ahead)
            self.depth, self.pitch = where(group, new_depth, self.depth), where(group, new_pitch, self.pitch)
            self.spacing, self.hi = where(group, new_spacing, self.spacing), where(group, hi, self.hi)
            self.shape = where(group, lattice.SHAPES.index(new_shape), self.shape)
            self.columns = where(group, new_columns or 0, self.columns)
        self.psi = where(rows, psi, self.psi)
        self.cos, self.sin = where(rows, xp.cos(psi), self.cos), where(rows, xp.sin(psi), self.sin)
        self.centre_w, self.end_u = where(rows, w_c, self.centre_w), where(rows, end_u, self.end_u)
        self.goal_x = where(rows, self.end_u + self.ahead, self.goal_x)
        self.lead_u = where(rows, u_c - self.depth / 2, self.lead_u)
        u_slot = u_c - self.depth / 2 + self.ahead
        self._plan(rows, u_slot)  # from its place in the new plan
        # on the way there: first along its lane to its place's row, or first across to its lane
        u_now, w_now = behaviours.to_frame(self.x, self.y, self.cos, self.sin)
        w_slot = cohesion.lateral_target(self.rank, self.centre_w, self.spacing)
        along = ways == WAYS.index("along")
        via_u, via_w = where(along, u_slot, u_now), where(along, w_now, w_slot)
        via_x, via_y = behaviours.to_world(via_u, via_w, self.cos, self.sin)
        via = rows & self.has_pose & (ways != WAYS.index("straight"))
        self.via_x, self.via_y = where(via, via_x, self.via_x), where(via, via_y, self.via_y)
        self.via = where(rows, via, self.via)
        self.revision = self.revision + rows

    def _places(self, shape: str, columns: int | None):
        """Every place of the formation of ``shape`` for this swarm's N (`hsi.lattice`), by
        place: ``(rank, rows ahead of the back row, row gaps, row)`` (arrays of N, the gaps a number)."""
        key = (shape, columns)
        if key not in self._place_cache:
            n = self.count
            ps = [lattice.place(j, n, shape, columns) for j in range(n)]
            self._place_cache[key] = (np.array([q.rank for q in ps], dtype=float), np.array([q.rows_ahead_of_back for q in ps], dtype=float),
                                      lattice.depth_rows(n, shape, columns), np.array([q.row for q in ps], dtype=np.int64))
        return self._place_cache[key]

    def on_tick(self, now: float):
        """Time passing: armed behaviours may expire, odometry (or the scan) may go stale or be
        fresh again (`SafetyRows.watch`). ``(changed, stop)``: the rows whose state changed, and
        those of them that are stale, to be sent a stop now (no odometry comes to answer)."""
        xp = self.xp
        self.mode, self.node, self.armed_at, expired = grammar.on_tick(self.mode, self.node, self.armed_at, now,
                                                                       self.machine.arm_timeout_s, xp)
        self._say(expired, "timeout")
        flip = self.safety.watch(now, self.odom_stamp, self.has_pose)
        stale = self.safety.stale
        if xp.any(flip):
            why = self.safety.stale_why
            back, went = flip & xp.not_(stale), flip & stale
            self._say(back & (why == 0), "odom back")
            self._say(back & (why == 1), "scan back")
            self._say(went & (why == 0), "odom stale")
            self._say(went & (why == 1), "scan stale")
        changed = expired | flip
        return changed, changed & stale

    def on_odom(self, fresh, x, y, theta, stamp, now: float):
        """New odometry for the rows of ``fresh``, judged by the plausibility gate at ``now`` (the
        receiver's clock; also for the latency prediction): ``(admitted, v, omega)``, the rows it
        admitted and their (v, omega) commands (0 elsewhere). A refused pose is counted and
        is as if it never came: the driver sends no command for it."""
        admitted = self.safety.gate.admit(fresh, x, y, stamp, now)
        return (admitted, *self._take_odom(admitted, x, y, theta, stamp, now))

    def on_odom_batch(self, rows: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray, stamp: np.ndarray,
                      now: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`on_odom` for the entries of a batch for ``rows`` of a core of `MANY` (a row may repeat:
        its entries are decided in order, as its agent would hear them, `hsi.swarm.rows.per_entry`):
        per entry, whether the gate admitted it and its (v, omega) command (0 where it did not)."""
        ok, v, omega = per_entry(self.n, rows, (x, y, theta, stamp), lambda fresh, *cols: self.on_odom(fresh, *cols, now))
        return ok, v, omega

    def _take_odom(self, fresh, x, y, theta, stamp, now: float):
        """Admitted odometry for the rows of ``fresh``: the (v, omega) commands (0 outside ``fresh``)."""
        xp = self.xp
        where = xp.where
        self.x, self.y, self.theta = where(fresh, x, self.x), where(fresh, y, self.y), where(fresh, theta, self.theta)
        self.safety.on_odom(fresh, self.x, self.y, self.theta, stamp, self.odom_stamp, self.has_pose, now)
        self.odom_stamp = where(fresh, stamp, self.odom_stamp)
        self.has_pose = self.has_pose | fresh
        first = fresh & xp.not_(self.planned_from_pose)
        if xp.any(first):
            self.planned_from_pose = self.planned_from_pose | first
            self._plan(first & (self.index <= self.m), self._along())
        return self._command(fresh, stamp, now)

    def on_scan(self, fresh, ranges: np.ndarray, stamp, angle_min: float, angle_increment: float, range_min: float,
                range_max: float) -> bool:
        """A new scan for the rows of ``fresh``: ``ranges`` as `Scan.array` (one robot) or
        ``(N, beams)`` (N robots; rows outside ``fresh`` are ignored), at the bearings the scan
        says; False (and ignored) when it has not the beams of this core's scanner."""
        return self.safety.on_scan(fresh, ranges, stamp, angle_min, angle_increment, range_min, range_max,
                                   self.x, self.y, self.theta, self.odom_stamp, self.has_pose)

    def _command(self, fresh, stamp, now: float):
        xp, m, c = self.xp, self.m, self.c
        go = fresh & (self.mode == MOVING) & (self.index <= m)
        v = omega = 0.0 * fresh
        late = fresh & (now - stamp > 0.0)  # odometry that took time to come: the robot has moved since
        if xp.any(go):
            x, y, theta = self.x, self.y, self.theta
            if self.sent is not None and xp.any(go & late):  # the pose predicted for when the command lands
                x, y, theta = xp.copy(x), xp.copy(y), xp.copy(theta)
                for r in xp.each(go & late):
                    s = float(xp.get(stamp, r))
                    pose = (float(xp.get(x, r)), float(xp.get(y, r)), float(xp.get(theta, r)))
                    px, py, pth = self.sent[r].predict(pose, s, now, max(0.0, now - s))
                    x, y, theta = xp.set(x, r, px), xp.set(y, r, py), xp.set(theta, r, pth)
            landing = (x, y, theta)
            steer = landing if c.predict_latency else (self.x, self.y, self.theta)  # (the filter judges the landing pose either way)
            on_path = go
            if xp.any(self.via):  # a point on the way first (`_replan`): reached, it is left behind
                near = go & self.via & (xp.hypot(self.via_x - steer[0], self.via_y - steer[1], c.accept_radius) <= c.accept_radius)
                self.via = self.via & xp.not_(near)
                on_path = go & xp.not_(self.via)
            self.index = advance(self.index, *steer[:2], self.path_x, self.path_dx, self.path_y, m, c.accept_radius, on_path, xp,
                                 y_offset=self.path_dy)
            arrived = go & (self.index > m)
            if xp.any(arrived):
                self._say(arrived, "goal")
                go = go & xp.not_(arrived)
            target = (point(self.path_x, self.path_dx, self.index), point(self.path_y, self.path_dy, self.index))
            if xp.any(self.via):
                target = (xp.where(self.via, self.via_x, target[0]), xp.where(self.via, self.via_y, target[1]))
            v, omega = self.control(steer, target, self.speed)
            v, omega = xp.where(go, v, 0.0), xp.where(go, omega, 0.0)
            if self.safety.filter:
                v, omega = self.safety.guard(go, *landing, stamp, now, v, omega)
        if self.sent is not None:  # the commands sent, for the prediction (with the filter alone: only while the loop lags)
            for r in xp.each(fresh if c.predict_latency else late):
                self.sent[r].record(now, float(xp.get(v, r)), float(xp.get(omega, r)))
        return v, omega

    def due(self, now: float):
        """The rows whose state is to be published now (and noted as published): on every change
        of mode, cohesion step or spacing; a new refusal count at most once a second (``now``:
        the run's clock)."""
        xp = self.xp
        modes, refused, interventions = self.modes, self.safety.gate.total_refused, self.safety.interventions
        due = (modes != self.pub_mode) | (self.cohesion_step != self.pub_step) | (self.spacing != self.pub_spacing)
        due = due | ((self.node != self.pub_node) & (modes <= MOVING))  # (a sequence shown on the move; not while stale or done)
        due = due | (self.revision != self.pub_revision)
        due = due | (((refused != self.pub_refused) | (interventions != self.pub_interventions)) & (now - self.pub_at >= 1.0))
        if xp.any(due):
            where = xp.where
            self.pub_mode, self.pub_step = where(due, modes, self.pub_mode), where(due, self.cohesion_step, self.pub_step)
            self.pub_node, self.pub_revision = where(due, self.node, self.pub_node), where(due, self.revision, self.pub_revision)
            self.pub_spacing, self.pub_refused = where(due, self.spacing, self.pub_spacing), where(due, refused, self.pub_refused)
            self.pub_interventions = where(due, interventions, self.pub_interventions)
            self.pub_at = where(due, now, self.pub_at)
        return due

    def _columns(self) -> tuple:
        """The row values a state is made of, in `_state_of`'s order."""
        safe = self.safety
        return (self.robots, self.index, self.mode, safe.stale, self.has_pose, self.x, self.y, self.start_x, self.path_y,
                self.cohesion_step, self.spacing, self.cause, self.armed_at, self.via, self.via_x, self.via_y, self.path_x,
                self.path_dx, self.path_dy, self.node, self.psi, self.shape, self.slot, safe.gate.total_refused,
                safe.interventions, safe.intervention_dv)

    def _state_of(self, stamp: float, speed, applied: tuple, robot, index, mode, stale, has_pose, x, y, start_x, path_y,
                  cohesion_step, spacing, cause, armed_at, via, via_x, via_y, path_x, path_dx, path_dy, node, psi, shape, slot,
                  refused, interventions, dv) -> RobotState:
        """One row's `RobotState` from its values (`_columns`; ``applied``: the decisions' count,
        latest and digest, the same for every row)."""
        k = int(index)
        mode = MODES[DONE if k > self.m else STALE if stale else int(mode)]
        k = min(k, self.m)
        x, y = (x, y) if has_pose else (start_x, path_y)
        armed_at = float(armed_at)
        begun = armed_at == armed_at and mode in (Mode.ARMED, Mode.MOVING)
        decided, last, sequence = applied
        return RobotState(
            robot=int(robot), stamp=stamp, mode=mode, cohesion_step=int(cohesion_step), spacing=float(spacing), waypoint=k,
            x=float(x), y=float(y), cause=cause,
            target=(float(via_x), float(via_y)) if via else (float(point(path_x, path_dx, k)), float(point(path_y, path_dy, k))),
            expires=armed_at + self.machine.arm_timeout_s if begun else None,
            armed=list(self.machine.shown[int(node)]) if begun else [], grammar=self.digest,
            heading=float(psi), formation=lattice.SHAPES[int(shape)], speed=float(speed), slot=int(slot),
            rejected_odom=int(refused), interventions=int(interventions), intervention_dv=round(float(dv), 6),
            decided=decided, last_decision=last, sequence=sequence,
        )

    def _applied(self) -> tuple:
        return len(self.applied), (self.applied[-1] if self.applied else None), digest(self.applied)

    def state(self, row: int, stamp: float) -> RobotState:
        """What row ``row`` says of itself (`RobotState`)."""
        get = self.xp.get
        speed = get(self.speed, row) if self.speed is not None else self._v0
        return self._state_of(stamp, speed, self._applied(), self.robots[row], *(get(c, row) for c in self._columns()[1:]))

    def states(self, rows, stamp: float) -> list[RobotState]:
        """`state` of each of ``rows``, its columns read at once (N rows: what a tick's changes
        publish; the same messages as one `state` call a row)."""
        if self.xp is not MANY:
            return [self.state(int(r), stamp) for r in rows]
        rows = np.asarray(rows, dtype=np.intp)
        columns = [c[rows].tolist() for c in self._columns()]
        speeds = self.speed[rows].tolist() if self.speed is not None else [self._v0] * len(rows)
        applied = self._applied()
        return [self._state_of(stamp, speed, applied, *values) for speed, *values in zip(speeds, *columns)]
