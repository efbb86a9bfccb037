"""One robot agent: grammar -> cohesion -> waypoints -> controller -> safety filter, wired to the bus.

Every robot runs its own agent and never talks to the others: it listens to the operator's
gestures, its own odometry and (with its safety filter, the default) its own laser scan, and
publishes its own velocity commands and state. Its decisions
are the swarm's decision core (`hsi.swarm.core`) for one row: `RobotAgent` is that core of one
robot, fed one message at a time, and does no I/O; `run_agent` is the coroutine that connects it
to a `Bus` on the robot's own keys (the vectorised kernel, `hsi.swarm.kernel`, is the other
driver of the same core, for N robots on the batch keys).

What it hears may be hostile or broken: odometry that the robot cannot have produced (a jump
faster than it can drive, a stamp from the future or long past, a pose outside the arena) is
refused by its plausibility gate (`hsi.swarm.plausible`), counted, and said in its state (``rejected_odom``); a flood
of gestures neither grows its memory (the log of applied events is bounded) nor stalls it (a gap
in an operator's sequence is fetched from the log at most once a second); any message on
``Keys.estop`` stops it, as ``Palm`` does.
"""

from __future__ import annotations

import logging
from collections import Counter

from hsi.clock import Clock
from hsi.config import AgentParams
from hsi.messages import CmdVel, GestureEvent, Mode, Odom, RobotState, Scan
from hsi.swarm.core import MODES, SwarmCore
from hsi.swarm.gesture_log import GestureLog
from hsi.swarm.plausible import GateRows, Limits, Reason
from hsi.swarm.rows import ONE
from hsi.swarm.waypoints import Point, waypoints
from hsi.transport import Bus, Keys
from hsi.transport.wire import NativeWire, Wire

log = logging.getLogger("hsi.agent")


class RobotAgent:
    """The decisions of one robot: a `SwarmCore` of one row, held as one robot's numbers
    (`hsi.swarm.rows.ONE`), fed one message at a time. Feed it gestures and odometry; it answers
    commands."""

    def __init__(self, params: AgentParams, limits: Limits | None = None) -> None:
        self.p = params
        self.core = SwarmCore([params], limits, ONE)
        self.gate = PlausibilityView(self.core.gate)

    # -- what it is (its core's one row) -------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.core.done

    @property
    def mode(self) -> Mode:
        return MODES[self.core.modes]

    @property
    def stale(self) -> bool:
        return self.core.stale

    @property
    def spacing(self) -> float:
        return self.core.spacing

    @property
    def cohesion_step(self) -> int:
        return self.core.cohesion_step

    @property
    def index(self) -> int:
        return self.core.index

    @property
    def start_x(self) -> float:
        return self.core.start_x

    @property
    def path(self) -> list[Point]:
        c = self.core
        return waypoints(c.path_x, c.path_y, c.goal_x, c.m)

    @property
    def last_cause(self) -> str:
        return self.core.cause

    @last_cause.setter
    def last_cause(self, cause: str) -> None:
        self.core.cause = cause

    # -- the decisions -------------------------------------------------------------------------
    def on_gesture(self, gesture: str, now: float) -> bool:
        """Apply one gesture event; True when the state changed."""
        return self.core.on_gesture(gesture, now)

    def on_tick(self, now: float) -> bool:
        """Time passing: an armed behaviour may expire, odometry may go stale."""
        return self.core.on_tick(now)

    def admit(self, odom: Odom, now: float) -> bool:
        """Whether ``odom`` is plausible (`hsi.swarm.plausible`); a refusal is counted, and the
        odometry must then be ignored, as if it never came."""
        return self.core.gate.admit(True, odom.x, odom.y, odom.stamp, now)

    def on_odom(self, odom: Odom, now: float | None = None) -> tuple[float, float]:
        """New odometry (``now``: this agent's clock, for latency compensation): returns the
        (v, omega) command to send."""
        v, omega = self.core.on_odom(True, odom.x, odom.y, odom.theta, odom.stamp, odom.stamp if now is None else now)
        return float(v), float(omega)

    def on_scan(self, scan: Scan) -> bool:
        """A new laser scan, for the safety filter; False (and ignored) when it does not have the
        beams of this robot's scanner (`hsi.config.LidarConfig`)."""
        core = self.core
        if len(scan.ranges) != 4 * len(core.scan_bearings):
            return False
        core.on_scan(True, scan.array, scan.stamp, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max)
        return True

    def due(self, now: float) -> bool:
        """Whether its state is to be published now (`SwarmCore.due`): noted as published."""
        return self.core.due(now)

    def state(self, stamp: float) -> RobotState:
        return self.core.state(0, stamp)


class PlausibilityView:
    """The gate of an agent's core, read as `PlausibilityGate` reads: refusals by reason and in all."""

    def __init__(self, rows: GateRows, row: int = 0) -> None:
        self.rows, self.row = rows, row

    @property
    def refused(self) -> Counter[Reason]:
        return self.rows.refused_of(self.row)

    @property
    def total_refused(self) -> int:
        return int(self.rows.xp.get(self.rows.total_refused, self.row))


def replay(agent: "RobotAgent | SwarmCore", events: GestureLog) -> None:
    """Bring a late or restarted agent up to date: the operator's events so far, oldest first,
    through its own grammar."""
    for event in events.in_order():
        agent.on_gesture(event.gesture, event.stamp)


async def fetch_log(bus: Bus, keys: Keys, timeout_s: float, robot: int) -> GestureLog:
    """The gesture log of every operator that answers within ``timeout_s`` (empty if none)."""
    served, bad = GestureLog.from_replies(await bus.query(keys.gesture_log, timeout_s))
    if bad:
        log.warning("robot %d: ignored %d malformed gesture log replies", robot, bad)
    return served


MAX_APPLIED = 4096
"""Gesture events an agent remembers as applied (to tell repeats); beyond, the oldest half goes."""
FETCH_EVERY_S = 1.0
"""Seconds (the run's clock) between two fetches of the gesture log for a gap: a flood of gaps
cannot stall the agent."""


def bounded(applied: GestureLog, limit: int | None = None) -> GestureLog:
    """``applied``, or when it holds ``limit`` (default `MAX_APPLIED`) events or more, a log of
    its newest half: what a flood of new events can make an agent remember is bounded."""
    limit = MAX_APPLIED if limit is None else limit
    return applied if len(applied) < limit else GestureLog(applied.in_order()[-(limit // 2):])


class GestureIntake:
    """What an agent does with each gesture event it hears, before its grammar sees it: a repeat
    (or an event replayed already) is dropped; a gap in an operator's sequence is fetched from
    the gesture log, at most once every `FETCH_EVERY_S` of the run's clock; the log of applied
    events stays `bounded`. Shared by `run_agent` and the vectorised kernel's coroutine."""

    def __init__(self, bus: Bus, keys: Keys, clock: Clock, applied: GestureLog, timeout_s: float, robot: int) -> None:
        self.bus, self.keys, self.clock, self.applied = bus, keys, clock, applied
        self.timeout_s, self.robot = timeout_s, robot
        self.next_fetch = -float("inf")

    async def take(self, msg: GestureEvent) -> list[GestureEvent] | None:
        """The events to apply now, in order (the lost ones found, then ``msg``); None for a repeat."""
        if not self.applied.is_new(msg):
            return None
        self.applied = bounded(self.applied)
        found: list[GestureEvent] = []
        if (lost := self.applied.gap(msg)) and self.clock.now() >= self.next_fetch:
            self.next_fetch = self.clock.now() + FETCH_EVERY_S
            served = await fetch_log(self.bus, self.keys, self.timeout_s, self.robot)
            found = [e for e in served.in_order() if e.source == msg.source and e.seq in lost]
            if len(found) < len(lost):
                log.warning("robot %s: lost gesture events %d..%d from %s and could not fetch them all",
                            self.robot if self.robot >= 0 else "kernel", lost.start, lost.stop - 1, msg.source)
        for event in (*found, msg):
            self.applied.add(event)
        return [*found, msg]


async def run_agent(
    bus: Bus, keys: Keys, params: AgentParams, clock: Clock, *, wire: Wire | None = None, join_timeout_s: float = 1.0,
    limits: Limits | None = None,
) -> None:
    """The agent's coroutine: runs until cancelled.

    It declares its presence, subscribes, then asks the operator for the gestures shown so far
    (``hsi/gesture/log``) and replays them through its own grammar, so a robot that joins late
    or restarts holds the same mode and cohesion as the others. ``wire`` chooses the odometry
    and command keys and encodings (ours, or a ROS 2 robot's through zenoh-bridge-ros2dds);
    ``limits`` what its odometry may plausibly say (`hsi.swarm.plausible`; default: the robot's
    top speed and the stamps, no arena).
    """
    agent = RobotAgent(params, limits)
    me = params.robot
    wire = wire or NativeWire(keys)
    bus.declare_presence(keys.alive("robot", me))
    bus.serve(keys.state(me), lambda: agent.state(clock.now()).encode())  # for `hsi status`: read only
    topics = {keys.gesture: GestureEvent, keys.estop: GestureEvent, wire.odom_key(me): wire.odom_decoder}
    if params.controller.safety.enabled:  # its own laser scanner, for the safety filter
        topics[wire.scan_key(me)] = wire.scan_decoder
    inbox = bus.subscribe(topics)
    applied = await fetch_log(bus, keys, join_timeout_s, me)  # what this agent has applied
    replay(agent, applied)
    if len(applied):
        log.info("robot %d joined late: replayed the gesture log, now %s, cohesion step %d", me, agent.mode.value, agent.cohesion_step)
        agent.last_cause = "joined"
    intake = GestureIntake(bus, keys, clock, applied, join_timeout_s, me)

    def publish_state() -> None:
        """When the core says it is due (`SwarmCore.due`)."""
        if agent.due(now := clock.now()):
            bus.put(keys.state(me), agent.state(now))

    def command(stamp: float, v: float, omega: float) -> None:
        bus.put(wire.cmd_vel_key(me), CmdVel(robot=me, stamp=stamp, v=v, omega=omega), wire.cmd_vel_encoder)

    try:
        publish_state()
        while True:
            try:
                key, msg = await inbox.get(timeout_s=params.controller.stale_odom_s / 2)
            except TimeoutError:  # nothing heard for a while: maybe odometry went stale
                if agent.on_tick(clock.now()) and agent.stale:
                    command(clock.now(), 0.0, 0.0)
                publish_state()
                continue
            if key == keys.estop:  # whatever it says: stop, as Palm does
                agent.on_gesture("Palm", clock.now())
                agent.last_cause = "estop"
            elif isinstance(msg, GestureEvent):
                if (events := await intake.take(msg)) is None:
                    continue  # replayed already, or a repeat
                for event in events:
                    agent.on_gesture(event.gesture, clock.now())
            elif msg.robot != me:
                bus.stats.invalid[key] += 1  # odometry or a scan for somebody else on my key
                continue
            elif isinstance(msg, Scan):
                if not agent.on_scan(msg):
                    bus.stats.invalid[key] += 1  # not this robot's scanner (another beam count)
                    continue
            elif not agent.admit(msg, clock.now()):
                if agent.gate.total_refused == 1 or agent.gate.total_refused % 1000 == 0:
                    log.warning("robot %d: refused implausible odometry (%s), %d so far", me,
                                ", ".join(f"{r.value} {n}" for r, n in agent.gate.refused.items()), agent.gate.total_refused)
            else:
                command(msg.stamp, *agent.on_odom(msg, clock.now()))
            if agent.on_tick(clock.now()) and agent.stale:  # (also when only junk arrives)
                command(clock.now(), 0.0, 0.0)
            publish_state()
    finally:
        inbox.close()
