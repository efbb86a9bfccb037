"""The vectorised kernel: the swarm's decision core (`hsi.swarm.core`) for N robots on one bus.

Selected explicitly (``hsi run --agents vector``, ``hsi sweep --agents vector``) for big swarms in
simulation; every deployment runs one agent per robot (`hsi.swarm.agent`), the default
everywhere. Both are thin drivers of the same `SwarmCore`: the agent feeds it one robot's
messages on that robot's keys, the kernel feeds it every robot at once. Each robot still decides
alone, from its own odometry and the operator's gestures. Its odometry comes in one `OdomBatch`
per tick and its commands go out in one `CmdVelBatch` (``hsi/swarm/odom``,
``hsi/swarm/cmd_vel``); its states are every robot's own `RobotState`, on the robot's own key,
on the same changes (`SwarmCore.due`), and every robot declares its own presence and serves its
own state.

What is the kernel's own: which row each robot id is (`RowOf`), the batches it takes
(`take_scans`; the odometry's is the core's `SwarmCore.on_odom_batch`, which decides a robot
named twice entry by entry, in order) and the batch of commands it answers with. Every rule, the
plausibility gate, the emergency stop and the stop on stale odometry among them, is the core's.
``tests/swarm/test_kernel.py`` checks that N robots in one kernel decide as N agents of one
robot each, on recorded and on hostile inputs; ``tests/test_big_swarm.py`` that whole runs give
the same summary and states.
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np

from hsi.clock import Clock
from hsi.config import AgentParams
from hsi.messages import CmdVelBatch, GestureEvent, OdomBatch, Override, ScanBatch
from hsi.swarm.agent import GestureIntake, fetch_history, replay
from hsi.swarm.core import SwarmCore
from hsi.swarm.plausible import Limits
from hsi.swarm.safety import Hits
from hsi.transport import Bus, Keys

log = logging.getLogger("hsi.kernel")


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


class RowOf:
    """Which row of a core each robot id is."""

    def __init__(self, robots: np.ndarray) -> None:
        self.of = np.full(int(robots.max()) + 1, -1, dtype=np.int64)
        self.of[robots] = np.arange(len(robots))

    def __call__(self, ids: np.ndarray) -> np.ndarray:
        """The row of each id, -1 for an id the core does not hold."""
        known = ids < len(self.of)
        known[known] = self.of[ids[known]] >= 0
        return np.where(known, self.of[np.minimum(ids, len(self.of) - 1)], -1)


def take_scans(core: SwarmCore, row_of: RowOf, scans: ScanBatch) -> bool:
    """A batch of laser scans for the rows it names (an entry for a robot the core does not
    run is ignored; a later entry for the same robot wins); False for scans of another number
    of beams than the core's scanner (`SwarmCore.on_scan`). Only the returns are handed on."""
    if scans.beams != core.safety.beams:
        return False
    rows = row_of(np.asarray(scans.robot, dtype=np.int64))
    entry, beam, rho = scans.returns
    if len(rows) == core.n and (rows == np.arange(core.n)).all():  # every robot, in row order (the world's batches)
        return core.on_scan(np.ones(core.n, dtype=bool), Hits(entry, beam, rho), scans.stamp, scans.angle_min,
                            scans.angle_increment, scans.range_min, scans.range_max)
    known = rows >= 0
    _, from_end = np.unique(rows[::-1], return_index=True)  # a later entry for the same robot wins
    last = np.zeros(len(rows), dtype=bool)
    last[len(rows) - 1 - from_end] = True
    pick = known & last
    fresh = np.zeros(core.n, dtype=bool)
    fresh[rows[pick]] = True
    keep = np.flatnonzero(pick[entry])
    row = rows[entry[keep]]
    order = np.argsort(row, kind="stable")  # (rows ascending, each row's beams in order)
    hits = Hits(row[order], beam[keep][order], rho[keep][order])
    return core.on_scan(fresh, hits, scans.stamp, scans.angle_min, scans.angle_increment, scans.range_min, scans.range_max)


async def run_kernel(bus: Bus, keys: Keys, params: Sequence[AgentParams], clock: Clock, *,
                     join_timeout_s: float = 1.0, limits: Limits | None = None) -> None:
    """The kernel's coroutine, until cancelled: `hsi.swarm.agent.run_agent` for every robot of
    ``params`` at once, on one bus. Each robot declares its own presence and serves its own
    state; the kernel hears gestures, the e-stop, the Resume and odometry batches, and answers
    each batch with one batch of commands."""
    k = SwarmCore(params, limits)
    row_of = RowOf(k.robots)
    for row, robot in enumerate(k.robots.tolist()):
        bus.declare_presence(keys.alive("robot", robot))
        bus.serve(keys.state(robot), lambda row=row: k.state(row, clock.now()).encode())
    topics = {keys.gesture: GestureEvent, keys.estop: Override, keys.resume: Override, keys.odom_batch: OdomBatch}
    if k.safety.filter:
        topics[keys.scan_batch] = ScanBatch
    inbox = bus.subscribe(topics, maxsize=4096)
    applied, overrides = await fetch_history(bus, keys, join_timeout_s, -1)
    replay(k, applied, overrides)
    if len(applied) or len(overrides):
        log.info("kernel of %d robots joined late: replayed the gesture log (%d) and the overrides (%d)", k.n, len(applied),
                 len(overrides))
        k.note("joined")
    intake = GestureIntake(bus, keys, clock, applied, join_timeout_s, -1)
    intake.replayed(overrides)
    warned = 0

    def publish_states() -> None:
        now = clock.now()
        for state in k.states(np.flatnonzero(k.due(now)), now):
            bus.put(keys.state(state.robot), state)

    def tick(commands: _Commands) -> None:
        now = clock.now()
        _, stop = k.on_tick(now)  # (also when only junk arrives)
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
            if key == keys.estop:  # whatever it says: stop
                commands.add(k.robots[k.on_estop(now)], now, 0.0, 0.0)
            elif key == keys.resume:
                if intake.new_resume(msg):
                    k.on_resume(now)
            elif isinstance(msg, GestureEvent):
                if (events := await intake.take(msg)) is None:
                    continue  # replayed already, or a repeat
                for event in events:
                    k.on_gesture(event.gesture, clock.now())
            elif isinstance(msg, ScanBatch):
                if not take_scans(k, row_of, msg):
                    bus.stats.invalid[key] += 1
                    continue
            else:
                rows = row_of(np.asarray(msg.robot, dtype=np.int64))
                if not (known := rows >= 0).all():
                    bus.stats.invalid[key] += int((~known).sum())  # odometry of robots this kernel does not run
                rows = rows[known]
                x, y, theta = (np.asarray(c, dtype=float)[known] for c in (msg.x, msg.y, msg.theta))
                before = int(k.safety.gate.total_refused.sum())
                ok, v, omega = k.on_odom_batch(rows, x, y, theta, np.full(len(rows), msg.stamp), now)
                if (total := int(k.safety.gate.total_refused.sum())) > before and (warned == 0 or total // 1000 > warned // 1000):
                    log.warning("kernel: refused implausible odometry, %d so far", total)
                    warned = total
                commands.add(k.robots[rows[ok]], msg.stamp, v[ok], omega[ok])
            tick(commands)
    finally:
        inbox.close()
