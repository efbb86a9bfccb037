"""The scripted operator: watches the swarm's odometry, as a person would, and shows the
planned gestures to its `Eyes` at the camera's frame rate; what the eyes emit goes on the bus."""

from __future__ import annotations

import json
import logging
import math
import uuid
from collections import deque

import numpy as np

from hsi.clock import Clock
from hsi.config import Operator, OperatorPlace
from hsi.messages import GestureEvent, HandShown, OdomBatch
from hsi.operator.feedback import EyesFeed
from hsi.operator.plan import PlanStep
from hsi.swarm.gesture_log import GestureLog
from hsi.swarm.plausible import GateRows, Limits, PlausibilityGate
from hsi.transport import Bus, Keys
from hsi.transport.wire import NativeWire, Wire
from hsi.vision.eyes import Eyes

log = logging.getLogger("hsi.operator")
HAND_REPEAT_S = 0.2
"""s between repeats of what the hand shows (`HandShown`): cameras that start late, or lose a
message, see the hand within a few of their frames."""


class GestureSchedule:
    """What the hand shows over time: each queued gesture for ``hold_s``, then ``gap_s`` of nothing."""

    def __init__(self, hold_s: float, gap_s: float) -> None:
        self.hold_s, self.gap_s = hold_s, gap_s
        self._queue: deque[str] = deque()
        self._current, self._until = "None", 0.0

    @property
    def busy(self) -> bool:
        return bool(self._queue) or self._current != "None"

    def show(self, gestures: tuple[str, ...]) -> None:
        self._queue.extend(gestures)

    def at(self, t: float) -> str:
        while t >= self._until and (self._queue or self._current != "None"):
            if self._current != "None" and self.gap_s > 0:
                self._current, self._until = "None", self._until + self.gap_s
            elif self._queue:
                self._current, self._until = self._queue.popleft(), max(self._until, t) + self.hold_s
            else:
                self._current = "None"
        return self._current


class Sightings:
    """Where each of robots ``0..n-1`` was first seen and last seen along +x (m), and in what
    order they were first seen: a dict's bookkeeping in arrays (ten thousand robots' odometry
    a tick)."""

    def __init__(self, n: int) -> None:
        self.first, self.latest = np.full(n, np.nan), np.full(n, np.nan)
        self._order: list[np.ndarray] = []
        self.count = 0  # robots seen

    def add(self, ids: np.ndarray, xs: np.ndarray) -> None:
        """Robot ``ids[k]`` seen at ``xs[k]``, in order (a later sighting of the same robot wins)."""
        ids, xs = np.asarray(ids, dtype=np.intp), np.asarray(xs, dtype=float)
        if not len(ids):
            return
        if len(ids) > 1 and not (ids[1:] > ids[:-1]).all():  # (repeats: each robot's first, then its last)
            _, at = np.unique(ids, return_index=True)
            firsts = np.sort(at)
            _, back = np.unique(ids[::-1], return_index=True)
            lasts = len(ids) - 1 - back
        else:
            firsts = lasts = np.arange(len(ids))
        new = firsts[np.isnan(self.first[ids[firsts]])]
        if len(new):  # first sightings, in the order they came
            self.first[ids[new]] = xs[new]
            self._order.append(ids[new])
            self.count += len(new)
        self.latest[ids[lasts]] = xs[lasts]

    def add_one(self, robot: int, x: float) -> None:
        if self.first[robot] != self.first[robot]:  # (nan: not seen before)
            self.first[robot] = x
            self._order.append(np.array([robot]))
            self.count += 1
        self.latest[robot] = x

    def travelled(self) -> list[float]:
        """Each robot's latest minus first x (m), in the order they were first seen."""
        order = np.concatenate(self._order) if self._order else np.zeros(0, np.intp)
        self._order = [order]
        return (self.latest[order] - self.first[order]).tolist()


async def run_scripted_operator(
    bus: Bus, keys: Keys, clock: Clock, plan: list[PlanStep], eyes: Eyes, cfg: Operator,
    *, robots: int, wire: Wire | None = None, source: str | None = None, limits: Limits | None = None,
    refusals: dict[int, int] | None = None, batch: bool = False, hand_at: OperatorPlace | None = None, recognise: bool = True,
    grammar: dict | None = None,
) -> None:
    """Runs the plan to its end (then keeps the hand down until cancelled).

    Progress is the distance the robots have travelled along +x since the operator first saw
    them (the start line, give or take the start-pose noise): their mean, or with
    ``cfg.trigger == "last"`` that of the robot furthest behind, as a careful person would
    wait for the last robot to clear an obstacle.

    Odometry the robots cannot have produced is refused, as a person would not believe a robot
    that jumped across the arena: one `PlausibilityGate` per robot (``limits``; default: the
    check; only robots 0..robots-1, each on its own key, are believed in any case).
    ``refusals``, when given, is kept up to date with each robot's count of refused odometry.
    ``batch``: the odometry comes as `OdomBatch` (a world run with the vectorised kernel), judged
    by the same gates as rows (`hsi.swarm.plausible.GateRows`).

    ``hand_at``: where the operator stands; what the hand shows then goes on
    ``hsi/operator/hand`` (`HandShown`) at every change and every `HAND_REPEAT_S` (for the robots'
    simulated cameras, and the run's decision latency). Without ``recognise`` (onboard
    perception) nobody recognises for the robots: no gesture event is published. ``grammar``
    (``{"digest", "name"}``): the grammar it commands with, served on ``hsi/grammar``."""
    wire = wire or NativeWire(keys)
    refusals = {} if refusals is None else refusals
    gates: dict[int, PlausibilityGate] = {}
    source = source or uuid.uuid4().hex[:12]  # by default new at every start, so robots tell restarts apart
    shown = GestureLog()  # every event published, served to late-joining robots
    bus.declare_presence(keys.alive("operator"))
    bus.serve(keys.gesture_log, shown.encode)
    if grammar is not None:  # what it commands with: a robot of the secure profile with another holds still
        bus.serve(keys.grammar, lambda: json.dumps(grammar).encode())
    if batch:
        odom = bus.subscribe({keys.odom_batch: OdomBatch}, maxsize=64)
        gate_array = GateRows(limits, robots) if limits is not None else None
    else:
        odom = bus.subscribe({wire.odom_key("*"): wire.odom_decoder}, maxsize=4 * robots + 16)
    feed = EyesFeed(bus, keys)  # what the eyes see, while a console is up
    seen = Sightings(robots)  # where each robot was first and last seen: progress counts from the first
    hand, steps, seq = GestureSchedule(cfg.hold_s, cfg.gap_s), deque(plan), 0
    period, k, t0 = 1.0 / eyes.fps, 0, clock.now()

    def believe_batch(b: OdomBatch) -> None:
        """What the loop below does for each Odom, for a batch of them (robot by robot, in order)."""
        ids = np.asarray(b.robot, dtype=np.int64)
        e = np.flatnonzero(ids < robots)
        xs, ys = np.asarray(b.x, dtype=float), np.asarray(b.y, dtype=float)
        if gate_array is not None:
            before = int(gate_array.total_refused.sum())
            ok = gate_array.admit_batch(ids[e], xs[e], ys[e], np.full(len(e), b.stamp), clock.now())
            for r in ids[e[~ok]].tolist():
                refusals[r] = int(gate_array.total_refused[r])
            if before == 0 and not ok.all():
                log.warning("refused implausible odometry of %d robots; counting the rest", int((~ok).sum()))
            e = e[ok]
        seen.add(ids[e], xs[e])
    repeat_every = max(1, round(cfg.repeat_s / period))  # frames between repeats of the latest event
    last_shown, shown_at = None, -float("inf")  # (onboard: what the hand showed, and when it was last said)
    try:
        while True:
            t = t0 + k * period
            await clock.sleep_until(t)
            k += 1
            while (item := odom.get_nowait()) is not None:
                key, o = item
                if isinstance(o, OdomBatch):
                    believe_batch(o)
                    continue
                if not 0 <= o.robot < robots or wire.robot_of(key) != o.robot:
                    continue  # not one of this swarm's robots, or not on its own key
                if limits is not None:
                    if (gate := gates.get(o.robot)) is None:  # (one gate a robot, made once)
                        gate = gates[o.robot] = PlausibilityGate(limits)
                    if not gate.admit(o, clock.now()):
                        refusals[o.robot] = gate.total_refused
                        if gate.total_refused == 1:
                            log.warning("robot %d: refused implausible odometry (%s); counting the rest", o.robot,
                                        next(iter(gate.refused)).value)
                        continue
                seen.add_one(o.robot, o.x)
            if steps and not hand.busy and steps[0].timed:
                if t - t0 >= steps[0].at:
                    step = steps.popleft()
                    log.info("t=%.2f s: showing %s", t, ",".join(step.gestures))
                    hand.show(step.gestures)
            elif steps and not hand.busy and seen.count == robots:
                travelled = seen.travelled()
                progress = min(travelled) if cfg.trigger == "last" else sum(travelled) / robots
                if progress >= steps[0].at:
                    step = steps.popleft()
                    log.info("t=%.2f s progress %.2f m: showing %s", t, progress, ",".join(step.gestures))
                    hand.show(step.gestures)
            showing = hand.at(t)
            if hand_at is not None:
                if showing != last_shown or t - shown_at >= HAND_REPEAT_S:
                    last_shown, shown_at = showing, t
                    bus.put(keys.hand, HandShown(stamp=t, gesture=showing, x=hand_at.x, y=hand_at.y,
                                                 facing=math.radians(hand_at.facing_deg)))
            if not recognise:
                continue
            for det in eyes.see(showing, t):
                event = GestureEvent(gesture=det.gesture, stamp=det.t, seq=seq, confidence=det.confidence, source=source)
                shown.add(event)
                bus.put(keys.gesture, event)
                seq += 1
            feed.tick(eyes, t, showing)
            if shown.latest is not None and k % repeat_every == 0:
                # The latest event again: a robot that lost it (or any before it: it sees the gap
                # and asks for the log) catches up; the others drop it as a duplicate.
                bus.put(keys.gesture, shown.latest)
    finally:
        odom.close()
        feed.close()
