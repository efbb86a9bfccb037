"""The swarm's decisions, written once: N robots as arrays, one row per robot; one robot is N = 1.

Each robot decides alone, from its own odometry and the operator's gestures; a row holds what
one robot knows (grammar mode and armed time, spacing, cohesion step, pose and its stamp,
waypoint path and index, staleness, plausibility gate, what it last published) and every rule is
one function over the rows: the grammar (`hsi.swarm.grammar`), cohesion (`hsi.swarm.cohesion`),
waypoints and their advance (`hsi.swarm.waypoints`), the heading controller
(`hsi.swarm.controller`), the plausibility gate (`hsi.swarm.plausible`), the latency prediction
(`hsi.swarm.predict`, row by row) and, here, the stale-odometry rule and the publish-on-change
rule. No I/O, no clock of its own, no torch, no world.

Two thin drivers feed it: `hsi.swarm.agent.run_agent`, one robot's process on its own keys
(`RobotAgent` is a core of one row), and `hsi.swarm.kernel.run_kernel`, every robot of a
simulation on the batch keys. The rows a call concerns are ``rows``, an array of row indices
with no row twice, and its inputs are arrays of one entry per row of ``rows``.

The results do not depend on the rows held beside a robot: numpy's elementwise operations are
the same for one entry as for ten thousand, and the one operation that may differ from Python's
``math`` by an ulp (``hypot``) is redone with ``math.hypot`` wherever an ulp could change a
decision (`hsi.geometry.hypot_exact`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hsi.config import AgentParams
from hsi.messages import Mode, RobotState
from hsi.swarm import cohesion, grammar
from hsi.swarm.controller import unicycle
from hsi.swarm.grammar import MOVING, Action
from hsi.swarm.plausible import GateRows, Limits
from hsi.swarm.predict import CommandHistory
from hsi.swarm.waypoints import advance, point, step

MODES = (*grammar.GRAMMAR_MODES, Mode.DONE, Mode.STALE)
"""A row's published mode by code: the grammar's three, then DONE and STALE."""
DONE, STALE = 3, 4
SHARED = ("count", "centre_y", "y_offset", "min_spacing", "max_spacing", "controller")
"""What every robot of one core shares (their places differ)."""


def by_occurrence(rows: np.ndarray) -> list[np.ndarray]:
    """Entry indices of ``rows`` in groups with no row twice: first occurrences, then second
    ones...: a batch that holds a robot twice is decided as that robot would hear it, in order."""
    if len(np.unique(rows)) == len(rows):
        return [np.arange(len(rows))]
    seen: dict[int, int] = {}
    nth = np.empty(len(rows), dtype=np.int64)
    for k, r in enumerate(rows.tolist()):
        nth[k] = seen[r] = seen.get(r, -1) + 1
    return [np.flatnonzero(nth == j) for j in range(int(nth.max()) + 1)]


class SwarmCore:
    """The decisions of ``len(params)`` robots, one row each (row ``i``: ``params[i]``). Feed it
    gestures, time and odometry; it answers commands and says which states changed."""

    def __init__(self, params: Sequence[AgentParams], limits: Limits | None = None) -> None:
        if not params:
            raise ValueError("the core needs at least one robot")
        p = params[0]
        for q in params:
            if any(getattr(q, f) != getattr(p, f) for f in SHARED):
                raise ValueError(f"robot {q.robot}: every robot of one core must share {', '.join(SHARED)}")
        self.robots = np.array([q.robot for q in params], dtype=np.int64)
        if len(set(self.robots.tolist())) != len(params):
            raise ValueError("a robot id appears twice")
        c = self.c = p.controller
        self.m = c.waypoints
        self.centre_y, self.y_offset, self.lo, self.hi = p.centre_y, p.y_offset, p.min_spacing, p.max_spacing
        self.control = unicycle(c.v0, c.kp, c.max_v, c.max_omega, c.slow_turns)
        self.n = n = len(params)
        self.all = np.arange(n)
        # each robot's place, from its id, the swarm's size and the shape
        self.rank = np.array([q.rank for q in params], dtype=float)
        self.start_x = np.array([q.own_start_x for q in params])
        self.goal_x = np.array([q.own_goal_x for q in params])
        # no arena given: the robot's speed and the stamps are still checked
        self.gate = GateRows(limits or Limits(arena=None, max_speed=c.max_v), n)
        self.mode, self.armed_at = grammar.initial(n)
        self.spacing = np.array([q.spacing for q in params])
        self.cohesion_step = np.zeros(n, dtype=np.int64)
        self.has_pose = np.zeros(n, dtype=bool)
        self.x, self.y, self.theta = np.zeros(n), np.zeros(n), np.zeros(n)
        self.odom_stamp = np.full(n, np.nan)  # nan: none yet
        self.path_x, self.path_dx, self.path_y = np.zeros(n), np.zeros(n), np.zeros(n)  # `waypoints`: (x_i, x_offset, y_n)
        self.index = np.zeros(n, dtype=np.int64)
        self.planned_from_pose = np.zeros(n, dtype=bool)  # replanned from the first odometry: a restarted robot is not at the start
        self.stale = np.zeros(n, dtype=bool)
        self.cause = np.full(n, "start", dtype=object)
        self.sent = [CommandHistory() for _ in range(n)] if c.predict_latency else None  # `hsi.swarm.predict`, per row
        # what each row last published (`due`): mode code, cohesion step, spacing, refusals, when
        self.pub_mode = np.full(n, -1, dtype=np.int64)
        self.pub_step = np.zeros(n, dtype=np.int64)
        self.pub_spacing = np.full(n, np.nan)
        self.pub_refused = np.zeros(n, dtype=np.int64)
        self.pub_at = np.full(n, -np.inf)
        self._plan(self.all, self.start_x)

    # -- what a row is ----------------------------------------------------------------------
    @property
    def done(self) -> np.ndarray:
        return self.index > self.m  # past the last of the M + 1 waypoints

    @property
    def modes(self) -> np.ndarray:
        """Each row's mode, as codes into `MODES`: DONE over STALE over the grammar's."""
        modes = self.mode.astype(np.int64)
        modes[self.stale] = STALE
        modes[self.index > self.m] = DONE
        return modes

    def _plan(self, rows: np.ndarray, x_from: np.ndarray) -> None:
        """New waypoints for ``rows``, from ``x_from`` to the goal at the lateral target."""
        self.path_x[rows] = x_from
        self.path_y[rows] = cohesion.lateral_target(self.rank[rows], self.centre_y, self.spacing[rows])
        self.path_dx[rows] = step(x_from, self.goal_x[rows], self.m)
        self.index[rows] = 0

    # -- the decisions ----------------------------------------------------------------------
    def on_gesture(self, gesture: str, now: float) -> np.ndarray:
        """Apply one gesture event to every robot not done: the mask of the rows whose state
        changed (they took an action of the grammar)."""
        acted, action = grammar.on_gesture(self.mode, self.armed_at, ~self.done, gesture, now)
        if action in (Action.CLOSER, Action.FARTHER):
            rows = np.flatnonzero(acted)
            before = self.spacing[rows]
            after = cohesion.next_spacing(before, action, self.y_offset, self.lo, self.hi)
            self.spacing[rows] = after
            moved = rows[after != before]  # a clamped step is no step
            self.cohesion_step[moved] += 1 if action is Action.CLOSER else -1
            self._plan(moved, np.where(self.has_pose[moved], self.x[moved], self.start_x[moved]))
        self.cause[acted] = gesture
        return acted

    def on_tick(self, now: float) -> np.ndarray:
        """Time passing: armed behaviours may expire, odometry may go stale (older than
        ``stale_odom_s``, or none yet) or be fresh again; the mask of the rows that changed.
        A row with no pose yet is not said stale: it has not started."""
        expired = grammar.on_tick(self.mode, self.armed_at, now, self.c.arm_timeout_s)
        self.cause[expired] = "timeout"
        stale = ~(now - self.odom_stamp <= self.c.stale_odom_s)  # (nan: no odometry yet, stale)
        flip = (stale != self.stale) & self.has_pose
        if np.count_nonzero(flip):
            self.stale[flip] = stale[flip]
            self.cause[flip & stale] = "odom stale"
            self.cause[flip & ~stale] = "odom back"
        return expired | flip

    def on_odom(self, rows: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray, stamp: np.ndarray,
                now: float) -> tuple[np.ndarray, np.ndarray]:
        """New odometry for ``rows``, admitted by the gate (``now``: the receiver's clock, for
        the latency prediction): their (v, omega) commands, one entry per row."""
        self.x[rows], self.y[rows], self.theta[rows], self.odom_stamp[rows] = x, y, theta, stamp
        self.has_pose[rows] = True
        first = ~self.planned_from_pose[rows]
        if np.count_nonzero(first):
            first = rows[first]
            self.planned_from_pose[first] = True
            first = first[self.index[first] <= self.m]
            self._plan(first, self.x[first])
        return self._command(rows, x, y, theta, stamp, now)

    def _command(self, rows, x, y, theta, stamp, now) -> tuple[np.ndarray, np.ndarray]:
        index = self.index[rows]
        go = (self.mode[rows] == MOVING) & (index <= self.m)
        if self.sent is not None:  # steer from the pose predicted for when the command lands
            x, y, theta = x.copy(), y.copy(), theta.copy()
            for e in np.flatnonzero(go).tolist():
                s = float(stamp[e])
                x[e], y[e], theta[e] = self.sent[rows[e]].predict((float(x[e]), float(y[e]), float(theta[e])), s, now,
                                                                  max(0.0, now - s))
        x0, dx, yn = self.path_x[rows], self.path_dx[rows], self.path_y[rows]
        index = advance(index, x, y, x0, dx, yn, self.m, self.c.accept_radius, go)
        self.index[rows] = index
        arrived = go & (index > self.m)
        if np.count_nonzero(arrived):
            self.cause[rows[arrived]] = "goal"
            go &= ~arrived
        v, omega = self.control((x, y, theta), (point(x0, dx, index), yn))
        if np.count_nonzero(go) != len(go) or not isinstance(v, np.ndarray):  # (v: a number without slow turns)
            v, omega = np.where(go, v, 0.0), np.where(go, omega, 0.0)
        if self.sent is not None:
            for r, cv, cw in zip(rows.tolist(), v.tolist(), omega.tolist()):
                self.sent[r].record(now, cv, cw)
        return v, omega

    def due(self, now: float) -> np.ndarray:
        """The mask of the rows whose state is to be published now (and noted as published):
        on every change of mode, cohesion step or spacing; a new refusal count at most once a
        second (``now``: the run's clock)."""
        modes, refused = self.modes, self.gate.total_refused
        due = (modes != self.pub_mode) | (self.cohesion_step != self.pub_step) | (self.spacing != self.pub_spacing)
        due |= (refused != self.pub_refused) & (now - self.pub_at >= 1.0)
        if np.count_nonzero(due):
            self.pub_mode[due], self.pub_step[due], self.pub_spacing[due] = modes[due], self.cohesion_step[due], self.spacing[due]
            self.pub_refused[due], self.pub_at[due] = refused[due], now
        return due

    def state(self, row: int, stamp: float) -> RobotState:
        """What row ``row`` says of itself (`RobotState`)."""
        k = int(self.index[row])
        mode = MODES[DONE if k > self.m else STALE if self.stale[row] else int(self.mode[row])]
        k = min(k, self.m)
        x, y = (float(self.x[row]), float(self.y[row])) if self.has_pose[row] else (float(self.start_x[row]), float(self.path_y[row]))
        armed_at = float(self.armed_at[row])
        return RobotState(
            robot=int(self.robots[row]), stamp=stamp, mode=mode, cohesion_step=int(self.cohesion_step[row]),
            spacing=float(self.spacing[row]), waypoint=k, x=x, y=y, cause=self.cause[row],
            target=(float(point(self.path_x[row], self.path_dx[row], k)), float(self.path_y[row])),
            expires=armed_at + self.c.arm_timeout_s if mode is Mode.ARMED and armed_at == armed_at else None,
            rejected_odom=int(self.gate.total_refused[row]),
        )
