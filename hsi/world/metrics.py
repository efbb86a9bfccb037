"""Swarm metrics: how the swarm as a whole moves, computed tick by tick from the world's poses.

From the swarm-behaviour metrics of Harriott, Seiffert, Hayes and Adams (*Biologically-inspired
human-swarm interaction metrics*, HFES 2014) and the swarm literature (Vicsek's order parameter
for polarization). For poses ``p_i = (x_i, y_i)``, headings ``theta_i``, ``i = 1..N``, centroid
``c = mean_i p_i``, the robots travelling along +x:

| metric            | per tick                                                        | unit |
|-------------------|-----------------------------------------------------------------|------|
| spread            | ``mean_i |p_i - c|``                                            | m    |
| lateral spread    | ``mean_i |y_i - c_y|`` (across the direction of travel)          | m    |
| centroid speed    | ``|c(t_k) - c(t_{k-1})| / (t_k - t_{k-1})`` (computed ticks; 0 at the first) | m/s |
| polarization      | ``|mean_i (cos theta_i, sin theta_i)|``: 1 all aligned, ~1/sqrt(N) random | -    |
| formation error   | ``mean_i |(p_i - c) - (q_i - q_bar)|``                           | m    |

``q_i = R(psi_i) (-row_i * pitch_i, rank_i * s_i)`` is robot ``i``'s slot (`hsi.lattice`: its
lateral rank across, its row from the front along, of the place ``slot`` of the shape
``formation``), ``q_bar`` their mean, all from robot ``i``'s latest `RobotState` stamped before the
tick (the start's before its first): ``s_i`` its ``spacing``, ``psi_i`` its ``heading`` (the
swarm's direction of travel), ``slot`` its place (None: its id) in ``formation``. ``pitch_i`` is the
world's distance between rows until the robot changes formation, then ``hsi.lattice.pitch`` of
the new shape at the spacing it then holds, as the agents take it; the new shape's columns are the
start's if it is the start's shape, else the default (states do not say the columns). The error is
translation-free (the swarm may be anywhere) but not rotation-free: the formation is held turned
by ``psi``, rows across the direction of travel, as the agents hold it. Before any turn or
formation change (``psi = 0``, the start's shape, each robot in its own slot) the slots are the
start formation's in the world frame, exactly.

**Response time** of a command (a `Command`: a gesture some robot acted on) at ``t_c``: the time
from ``t_c`` to the first computed tick at which the metric the command changes has covered 90 %
of the change it asked for, ``(m(t) - m_0) / (m* - m_0) >= 0.9``, looked for until the next
command of the same kind (cohesion: the next C or L; stop and resume: the next Palm or Peace) or
the end of the run; ``None`` if it is not reached by then, or if the change asked for is under
`NO_CHANGE` (a clamped step, a stop of a swarm standing still).

| command     | metric          | ``m_0``                                  | ``m*`` (asked for)                                    |
|-------------|-----------------|------------------------------------------|-------------------------------------------------------|
| C, L        | lateral spread  | at ``t_c``                                | the slots' lateral spread: each robot's place, shape and spacing as held when the window ends |
| Palm (stop) | centroid speed  | median over the second before ``t_c``     | 0 (so: below 10 % of the speed before)                 |
| Peace (resume) | centroid speed | at ``t_c``                              | ``v0 * k / N``: the k robots that resumed driving straight at the cruise speed ``v0`` |

So a cohesion step given while the swarm is stopped (``Palm Fist C Peace``) counts the wait for
``Peace`` in its response: the robots move only then.

Cost: one pass of a few numpy expressions over N per computed tick (`measure`; the slots are
recomputed only when a spacing changes): about 1 ms at N = 10 000 on the loaded 2-core
development machine, where a tick of the world takes about 80 ms, so every tick is computed
(``every`` = 1); ``every`` = k computes every k-th tick only. A tick is computed
``lag`` ticks after it is fed, so that the states stamped before it have arrived (the recorder
hears them a little after the world's tick): the live run and its recording give the same values.
Memory: ``lag`` pose arrays, and five numbers per computed tick.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from hsi import lattice

FRACTION = 0.9
"""The share of the asked-for change at which a command has responded."""
NO_CHANGE = 1e-3
"""m or m/s: an asked-for change smaller than this is none (no response time)."""
BEFORE_S = 1.0
"""s: a stop's speed before is the median over this long before the command."""
COMMANDS = {"Palm": "stop", "Peace": "resume", "C": "closer", "L": "farther"}
"""The gestures that change how the swarm moves, and what they ask for."""


# -- one tick: pure functions of the poses ----------------------------------------------------
def measure(poses: np.ndarray, slots: np.ndarray | None = None) -> tuple[float, float, float, float, np.ndarray]:
    """One tick's ``(spread, lateral spread, polarization, formation error, centroid)`` of
    ``poses`` ``(N, 3)`` (x, y, theta), the error against ``slots`` (`SlotLayout.slots`; nan
    without). One pass of a few numpy expressions over contiguous columns."""
    x, y, th = (np.ascontiguousarray(poses[:, k]) for k in range(3))
    cx, cy = x.mean(), y.mean()
    dx, dy = x - cx, y - cy
    spread_ = float(np.sqrt(dx * dx + dy * dy).mean())
    lateral = float(np.abs(dy).mean())
    pol = float(math.hypot(np.cos(th).mean(), np.sin(th).mean()))
    err = math.nan
    if slots is not None:
        ex, ey = dx - slots[:, 0], dy - slots[:, 1]
        err = float(np.sqrt(ex * ex + ey * ey).mean())
    return spread_, lateral, pol, err, np.array([cx, cy])


def spread(poses: np.ndarray) -> float:
    """Mean distance to the centroid (m); ``poses`` is ``(N, 3)``: x, y, theta."""
    return measure(poses)[0]


def lateral_spread(poses: np.ndarray) -> float:
    """Mean distance to the centroid across the direction of travel (m): ``mean |y_i - c_y|``."""
    return measure(poses)[1]


def polarization(poses: np.ndarray) -> float:
    """Alignment of the headings: ``|mean (cos theta, sin theta)|``, 1 when all point one way."""
    return measure(poses)[2]


@dataclass(frozen=True)
class SlotLayout:
    """Every robot's slot in the formation, in units of the lateral spacing (across) and rows (along)."""

    ranks: np.ndarray  # (N,) lateral rank: y = centre + rank * spacing
    rows: np.ndarray  # (N,) row, 0 = the front row
    row_pitch: float  # m between rows
    spacing: float  # m, the initial lateral spacing
    shape: str = "line"  # the start's shape (`hsi.lattice.Shape`)
    columns: int | None = None  # the start's columns asked for

    @classmethod
    def of(cls, n: int, shape: lattice.Shape = "line", columns: int | None = None, *, spacing: float,
           row_pitch: float) -> "SlotLayout":
        places = [lattice.place(i, n, shape, columns) for i in range(n)]
        return cls(ranks=np.array([p.rank for p in places]), rows=np.array([p.row for p in places], dtype=float),
                   row_pitch=float(row_pitch), spacing=float(spacing), shape=shape, columns=columns)

    @property
    def n(self) -> int:
        return len(self.ranks)

    def slots(self, spacing: np.ndarray) -> np.ndarray:
        """``(N, 2)``: each robot's slot at the lateral spacings ``spacing`` (N,), about their mean."""
        q = np.stack([-self.rows * self.row_pitch, self.ranks * spacing], axis=1)
        return q - q.mean(axis=0)

    def places(self, shape: str) -> tuple[np.ndarray, np.ndarray]:
        """``(ranks, rows)`` ``(N,)`` of every place of ``shape`` (the start's columns if it is the
        start's shape, else the default), indexed by place."""
        if shape == self.shape:
            return self.ranks, self.rows
        cached = self.__dict__.setdefault("_places", {})
        if shape not in cached:
            places = [lattice.place(i, self.n, shape, None) for i in range(self.n)]  # type: ignore[arg-type]
            cached[shape] = (np.array([p.rank for p in places], float), np.array([p.row for p in places], float))
        return cached[shape]

    def turned_slots(self, spacing: np.ndarray, slot: np.ndarray, shapes: list[str], heading: np.ndarray,
                     pitch: np.ndarray) -> np.ndarray:
        """``(N, 2)``: each robot's slot about their mean when robot ``i`` holds place ``slot[i]`` of
        ``shapes[i]`` at lateral spacing ``spacing[i]`` and row pitch ``pitch[i]``, turned by
        ``heading[i]`` (rad): ``R(psi) (-row * pitch, rank * s)``. Equal to `slots` for the start
        (every slot its id, the start's shape and pitch, heading 0)."""
        ranks, rows = self.placed(slot, shapes)
        u, v = -rows * pitch, ranks * spacing
        c, s = np.cos(heading), np.sin(heading)
        q = np.stack([c * u - s * v, s * u + c * v], axis=1)
        return q - q.mean(axis=0)

    def placed(self, slot: np.ndarray, shapes: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """``(ranks, rows)`` ``(N,)`` of each robot ``i`` in place ``slot[i]`` of ``shapes[i]``."""
        ranks, rows = np.empty(self.n), np.empty(self.n)
        for shape in set(shapes):
            mine = np.array([sh == shape for sh in shapes])
            r, w = self.places(shape)
            ranks[mine], rows[mine] = r[slot[mine]], w[slot[mine]]
        return ranks, rows

    def lateral_spread(self, spacing: np.ndarray, slot: np.ndarray | None = None, shapes: list[str] | None = None) -> float:
        """The slots' lateral spread at ``spacing``, robot ``i`` in place ``slot[i]`` of
        ``shapes[i]`` (None: each in its own place of the start's shape): what a swarm in
        formation would measure."""
        ranks = self.ranks if slot is None or shapes is None else self.placed(slot, shapes)[0]
        y = ranks * spacing
        return float(np.abs(y - y.mean()).mean())


def formation_error(poses: np.ndarray, slots: np.ndarray) -> float:
    """``mean_i |(p_i - c) - (q_i - q_bar)|`` (m) for slots about their mean (`SlotLayout.slots`)."""
    return measure(poses, slots)[3]


# -- commands ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Command:
    """A gesture that some robots acted on: at ``t`` (s on the run's clock: the gesture event's
    stamp, or the earliest ``seen`` of its `Decision`), ``robots`` of them changed their state."""

    t: float
    gesture: str  # Palm, Peace, C, L
    robots: int


def commands(events: Iterable[tuple[float, str]], states: Iterable[dict]) -> list[Command]:
    """The commands among ``events`` ((t, gesture), in the order applied): those some robot acted on.

    ``states`` are `RobotState` fields as dicts (``t``, ``robot``, ``mode``, ``cohesion_step``,
    ``cause``), in time order. A robot acted on gesture ``g`` when a state of it says cause ``g``
    and its mode or cohesion step differs from its previous state's (a state goes out again for
    other reasons with the old cause); the act belongs to the latest event of ``g`` at or before
    the state's stamp. (`Acts`, fed the states one by one.)"""
    acts = Acts()
    for st in states:
        acts.state(st["t"], st["robot"], st["mode"], st["cohesion_step"], st["cause"])
    return acts.commands(events)


class Acts:
    """The acts of a run on its commands, folded state by state (`commands`' rule): a state whose
    mode or cohesion step differs from the robot's previous one, with a command as its cause.
    Memory: one entry per robot and act, not per state."""

    def __init__(self) -> None:
        self._held: dict[int, tuple] = {}  # robot -> (mode, cohesion step) of its latest state
        self.acts: list[tuple[float, int, str]] = []  # (t, robot, gesture), in the order heard

    def state(self, t: float, robot: int, mode: str, cohesion_step: int, cause: str) -> None:
        now = (mode, cohesion_step)
        before, self._held[robot] = self._held.get(robot), now
        if cause in COMMANDS and before != now:
            self.acts.append((float(t), robot, cause))

    def commands(self, events: Iterable[tuple[float, str]]) -> list[Command]:
        """The commands among ``events`` ((t, gesture), in the order applied) that some act belongs to."""
        events = [(float(t), g) for t, g in events if g in COMMANDS]
        by_gesture: dict[str, tuple[list[int], list[float]]] = {}  # gesture -> its events' indices, suffix minima of their times
        for k, (t, g) in enumerate(events):
            by_gesture.setdefault(g, ([], []))[0].append(k)
        for g, (ks, low) in by_gesture.items():
            low.extend(events[k][0] for k in ks)
            for j in range(len(low) - 2, -1, -1):
                low[j] = min(low[j], low[j + 1])
        acted: list[set[int]] = [set() for _ in events]
        for t, robot, g in self.acts:
            if g in by_gesture:
                ks, low = by_gesture[g]
                # the latest event of g at or before t: the last whose suffix minimum is <= t is itself <= t
                j = bisect.bisect_right(low, t) - 1
                if j >= 0:
                    acted[ks[j]].add(robot)
        return [Command(t, g, len(a)) for (t, g), a in zip(events, acted) if a]


def command_events(gestures: Iterable[tuple[float, str]], decisions: Iterable[tuple[int, float, str]]) -> list[tuple[float, str]]:
    """The events commands come from: the gesture events ``(stamp, gesture)`` in the order
    applied; without any (onboard perception: nobody recognises for the swarm) each decision's
    height in order, at the earliest ``seen`` of its `Decision` messages ``(height, seen, gesture)``."""
    events = list(gestures)
    if events:
        return events
    seen: dict[int, tuple[float, str]] = {}
    for height, t, gesture in decisions:
        if height not in seen or t < seen[height][0]:
            seen[height] = (t, gesture)
    return [seen[h] for h in sorted(seen)]


def response_time(t: np.ndarray, m: np.ndarray, t_c: float, t_end: float, m0: float, target: float) -> float | None:
    """s from ``t_c`` to the first tick in ``(t_c, t_end)`` where ``m`` has covered `FRACTION` of
    the way from ``m0`` to ``target``; None when the way is under `NO_CHANGE` or is not covered."""
    if abs(target - m0) < NO_CHANGE:
        return None
    inside = (t >= t_c) & (t < t_end)
    done = inside & ((m - m0) / (target - m0) >= FRACTION)
    return float(t[np.argmax(done)] - t_c) if done.any() else None


# -- the accumulator --------------------------------------------------------------------------
class SwarmMetrics:
    """The metrics of a run, fed tick by tick (`tick`) and state by state (`state`).

    ``every``: compute every k-th tick fed; ``lag``: ticks held back until the states stamped
    before them are in (see the module's docstring)."""

    def __init__(self, formation: SlotLayout, *, every: int = 1, lag: int = 10) -> None:
        self.formation = formation
        self.every, self.lag = max(1, every), max(0, lag)
        self.spacing = np.full(formation.n, formation.spacing)
        self.slot = np.arange(formation.n)  # the place each robot holds
        self.shapes = [formation.shape] * formation.n  # the shape it holds it in
        self.heading = np.zeros(formation.n)  # rad, the direction of travel it holds the formation turned by
        self.pitch = np.full(formation.n, formation.row_pitch)  # m between its formation's rows
        self._start = True  # no turn or formation change yet: the slots are `SlotLayout.slots`
        self._states: list[tuple] = []  # (t, order, robot, spacing, slot, shape, heading), sorted, not yet applied
        self._order = 0
        self._pending: deque[tuple[float, np.ndarray]] = deque()
        self._fed = 0
        self._last: tuple[float, np.ndarray] | None = None  # the last computed tick's time and centroid
        self.series: dict[str, list[float]] = {k: [] for k in
                                               ("t", "spread_m", "lateral_spread_m", "centroid_speed_mps", "polarization",
                                                "formation_error_m")}
        self._held_at: list[tuple[float, np.ndarray, np.ndarray, list[str]]] = []  # (t, spacings, slots, shapes) at each change, for the targets

    def state(self, t: float, robot: int, spacing: float, *, slot: int | None = None, formation: str | None = None,
              heading: float = 0.0) -> None:
        """Robot ``robot`` holds ``spacing`` (m) from ``t`` on, in place ``slot`` (None: its id) of
        ``formation`` (None: the start's shape) turned by ``heading`` (rad): a `RobotState`'s
        stamp, spacing, slot, formation and heading."""
        if 0 <= robot < self.formation.n:
            slot = robot if slot is None or not 0 <= slot < self.formation.n else int(slot)
            bisect.insort(self._states, (t, self._order, robot, spacing, slot, formation or self.formation.shape,
                                         float(heading)))
            self._order += 1

    def tick(self, t: float, poses: np.ndarray) -> None:
        """The poses ``(N, 3)`` at ``t`` (s on the run's clock, the odometry's stamp); kept, not copied."""
        if self._fed % self.every == 0:
            self._pending.append((t, poses))
        self._fed += 1
        while len(self._pending) > self.lag:
            self._compute(*self._pending.popleft())

    def finish(self) -> None:
        """Compute the ticks held back (idempotent)."""
        while self._pending:
            self._compute(*self._pending.popleft())

    def _compute(self, t: float, poses: np.ndarray) -> None:
        changed = False
        placed = False
        while self._states and self._states[0][0] < t:
            _, _, robot, s, slot, shape, heading = self._states.pop(0)
            changed |= self.spacing[robot] != s
            self.spacing[robot] = s
            if shape != self.shapes[robot]:  # a formation change: the agents' new pitch, at the spacing they then hold
                self.pitch[robot] = lattice.pitch(shape, s)  # type: ignore[arg-type]
            if (slot, shape, heading) != (self.slot[robot], self.shapes[robot], self.heading[robot]):
                placed = True
                self.slot[robot], self.shapes[robot], self.heading[robot] = slot, shape, heading
        self._start = self._start and not placed
        if changed or placed or not self._held_at:
            self._held_at.append((t, self.spacing.copy(), self.slot.copy(), list(self.shapes)))
            self._slots = (self.formation.slots(self.spacing) if self._start else  # (only when a slot or spacing changes)
                           self.formation.turned_slots(self.spacing, self.slot, self.shapes, self.heading, self.pitch))
        spread_, lateral, pol, err, c = measure(poses, self._slots)
        speed = float(math.hypot(*(c - self._last[1])) / (t - self._last[0])) if self._last and t > self._last[0] else 0.0
        self._last = (t, c)
        for name, v in zip(self.series, (t, spread_, lateral, speed, pol, err), strict=True):
            self.series[name].append(v)

    def held_before(self, t: float) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """The spacings, places and shapes the robots held at the last computed tick before ``t``."""
        held = self._held_at[0][1:] if self._held_at else (self.spacing, self.slot, self.shapes)
        for at, *now in self._held_at:
            if at >= t:
                break
            held = tuple(now)
        return held  # type: ignore[return-value]

    def latest(self) -> dict | None:
        """The last computed tick's metrics (its time ``t`` on the run's clock; the centroid speed
        None at the first), or None before any."""
        if not self.series["t"]:
            return None
        out = {k: v[-1] for k, v in self.series.items()}
        if len(self.series["t"]) < 2:
            out["centroid_speed_mps"] = None
        return out

    def responses(self, cmds: list[Command], *, cruise_speed: float) -> list[dict]:
        """Each command's response (see the module's docstring); times as the commands' (the run's clock)."""
        self.finish()
        t = np.asarray(self.series["t"])
        if len(t) == 0:
            return []
        lateral, speed = np.asarray(self.series["lateral_spread_m"]), np.asarray(self.series["centroid_speed_mps"])
        end = float(t[-1]) + 1e-9
        out = []
        for k, c in enumerate(cmds):
            cohesion = c.gesture in ("C", "L")
            family = ("C", "L") if cohesion else ("Palm", "Peace")
            t_end = next((d.t for d in cmds[k + 1:] if d.gesture in family), end)
            at = max(int(np.searchsorted(t, c.t, side="right")) - 1, 0)  # the last tick at or before t_c
            if cohesion:
                m, m0, target = lateral, float(lateral[at]), self.formation.lateral_spread(*self.held_before(t_end))
            elif c.gesture == "Palm":
                before = speed[(t > c.t - BEFORE_S) & (t <= c.t)]
                m, m0, target = speed, float(np.median(before)) if len(before) else float(speed[at]), 0.0
            else:
                m, m0, target = speed, float(speed[at]), cruise_speed * c.robots / self.formation.n
            rt = response_time(t, m, c.t, t_end, m0, target)
            out.append({"gesture": c.gesture, "t": c.t, "robots": c.robots,
                        "metric": "lateral_spread_m" if cohesion else "centroid_speed_mps",
                        "from": round(m0, 4), "to": round(target, 4),
                        "response_s": None if rt is None else round(rt, 4)})
        return out

    def summary(self, cmds: list[Command], *, cruise_speed: float, t0: float = 0.0) -> dict:
        """Median, min and max over the computed ticks of each metric, and each command's response
        time; times in s since ``t0`` (the world's start)."""
        self.finish()
        out: dict = {"ticks": len(self.series["t"]), "every_ticks": self.every}
        for name, values in self.series.items():
            if name == "t":
                continue
            v = np.asarray(values)
            out[name] = ({"median": round(float(np.median(v)), 4), "min": round(float(v.min()), 4),
                          "max": round(float(v.max()), 4)} if len(v) else None)
        out["responses"] = [r | {"t": round(r["t"] - t0, 4)} for r in self.responses(cmds, cruise_speed=cruise_speed)]
        return out


class Ticks:
    """Odometry, message by message, as the world's ticks: a tick is complete when a sample with
    a newer stamp arrives (`add` returns it) or at the end (`flush`); a robot not heard at a
    stamp is where it was last; ticks before every robot 0..n-1 has been heard are left out."""

    def __init__(self, n: int) -> None:
        self.poses = np.full((n, 3), np.nan)
        self.stamp: float | None = None

    def add(self, t: float, robot: int, x: float, y: float, theta: float) -> tuple[float, np.ndarray] | None:
        done = self.flush() if self.stamp is not None and t != self.stamp else None
        self.stamp = t
        if 0 <= robot < len(self.poses):
            self.poses[robot] = (x, y, theta)
        return done

    def flush(self) -> tuple[float, np.ndarray] | None:
        """The tick being filled (a copy of the poses), when every robot has been heard."""
        if self.stamp is None or np.isnan(self.poses).any():
            return None
        return self.stamp, self.poses.copy()
