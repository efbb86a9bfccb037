"""One robot agent: grammar -> cohesion -> waypoints -> controller, wired to the bus.

Every robot runs its own agent and never talks to the others: it listens to the operator's
gestures and its own odometry, and publishes its own velocity commands and state. `RobotAgent`
holds the logic and does no I/O; `run_agent` is the coroutine that connects it to a `Bus`.

What it hears may be hostile or broken: odometry that the robot cannot have produced (a jump
faster than it can drive, a stamp from the future or long past, a pose outside the arena) is
refused by its `PlausibilityGate`, counted, and said in its state (``rejected_odom``); a flood
of gestures neither grows its memory (the log of applied events is bounded) nor stalls it (a gap
in an operator's sequence is fetched from the log at most once a second); any message on
``Keys.estop`` stops it, as ``Palm`` does.
"""

from __future__ import annotations

import logging

from hsi.clock import Clock
from hsi.config import AgentParams
from hsi.messages import CmdVel, GestureEvent, Mode, Odom, RobotState
from hsi.swarm import cohesion, grammar
from hsi.swarm.controller import unicycle
from hsi.swarm.gesture_log import GestureLog
from hsi.swarm.plausible import Limits, PlausibilityGate
from hsi.swarm.predict import CommandHistory
from hsi.swarm.waypoints import Point, advance, waypoints
from hsi.transport import Bus, Keys
from hsi.transport.wire import NativeWire, Wire

log = logging.getLogger("hsi.agent")


class RobotAgent:
    """The decision logic of one robot. Feed it gestures and odometry; it answers commands."""

    def __init__(self, params: AgentParams, limits: Limits | None = None) -> None:
        self.p = params
        # this robot's place, computed once from its id, the swarm's size and the shape
        self.rank, self.start_x, self.goal_x = params.rank, params.own_start_x, params.own_goal_x
        c = params.controller
        # no arena given: the robot's speed and the stamps are still checked
        self.gate = PlausibilityGate(limits or Limits(arena=None, max_speed=c.max_v))
        self.control = unicycle(c.v0, c.kp, c.max_v, c.max_omega, c.slow_turns)
        self.grammar = grammar.GrammarState()
        self.spacing = params.spacing
        self.cohesion_step = 0
        self.pose: tuple[float, float, float] | None = None
        self.odom_stamp: float | None = None
        self.path: list[Point] = self._plan(self.start_x)
        self.planned_from_pose = False  # replanned from the first odometry: a restarted robot is not at the start
        self.index = 0
        self.stale = False
        self.last_cause = "start"
        self.sent = CommandHistory()

    # -- decisions ---------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.index >= len(self.path)

    @property
    def mode(self) -> Mode:
        if self.done:
            return Mode.DONE
        if self.stale:
            return Mode.STALE
        return self.grammar.mode

    def _plan(self, x_from: float) -> list[Point]:
        y_n = cohesion.lateral_target(self.rank, self.p.centre_y, self.spacing)
        return waypoints(x_from, y_n, self.goal_x, self.p.controller.waypoints)

    def _apply(self, action: grammar.Action | None, cause: str) -> bool:
        if action is None:
            return False
        self.last_cause = cause
        if action in (grammar.Action.CLOSER, grammar.Action.FARTHER):
            before = self.spacing
            self.spacing = cohesion.next_spacing(
                self.spacing, action, self.p.y_offset, self.p.min_spacing, self.p.max_spacing
            )
            if self.spacing != before:
                self.cohesion_step += 1 if action is grammar.Action.CLOSER else -1
                if not self.done:
                    self.path, self.index = self._plan(self.pose[0] if self.pose else self.start_x), 0
        return True

    def on_gesture(self, gesture: str, now: float) -> bool:
        """Apply one gesture event; True when the state changed."""
        if self.done:
            return False
        self.grammar, action = grammar.on_gesture(self.grammar, gesture, now)
        return self._apply(action, gesture)

    def on_tick(self, now: float) -> bool:
        """Time passing: an armed behaviour may expire, odometry may go stale."""
        self.grammar, action = grammar.on_tick(self.grammar, now, self.p.controller.arm_timeout_s)
        changed = self._apply(action, "timeout")
        stale = self.odom_stamp is None or now - self.odom_stamp > self.p.controller.stale_odom_s
        if stale != self.stale and self.pose is not None:
            self.stale, self.last_cause, changed = stale, "odom stale" if stale else "odom back", True
        return changed

    def admit(self, odom: Odom, now: float) -> bool:
        """Whether ``odom`` is plausible (`PlausibilityGate`); a refusal is counted, and the
        odometry must then be ignored, as if it never came."""
        return self.gate.admit(odom, now)

    def on_odom(self, odom: Odom, now: float | None = None) -> tuple[float, float]:
        """New odometry (``now``: this agent's clock, for latency compensation): returns the
        (v, omega) command to send."""
        self.pose, self.odom_stamp = (odom.x, odom.y, odom.theta), odom.stamp
        now = odom.stamp if now is None else now
        if not self.planned_from_pose:
            self.planned_from_pose = True
            if not self.done:
                self.path, self.index = self._plan(odom.x), 0
        v, omega = self._command(now)
        self.sent.record(now, v, omega)
        return v, omega

    def _command(self, now: float) -> tuple[float, float]:
        if self.grammar.mode is not Mode.MOVING or self.done:
            return 0.0, 0.0
        pose = self.pose
        if self.p.controller.predict_latency:
            lag = max(0.0, now - self.odom_stamp)
            pose = self.sent.predict(pose, self.odom_stamp, now, lag)
        self.index = advance(self.index, pose[0], pose[1], self.path, self.p.controller.accept_radius)
        if self.done:
            self.last_cause = "goal"
            return 0.0, 0.0
        return self.control(pose, self.path[self.index])

    def state(self, stamp: float) -> RobotState:
        x, y, _ = self.pose or (self.start_x, self.path[0][1], 0.0)
        return RobotState(
            robot=self.p.robot, stamp=stamp, mode=self.mode, cohesion_step=self.cohesion_step,
            spacing=self.spacing, waypoint=min(self.index, len(self.path) - 1), x=x, y=y, cause=self.last_cause,
            target=self.path[min(self.index, len(self.path) - 1)] if self.path else None,
            expires=(self.grammar.armed_at + self.p.controller.arm_timeout_s
                     if self.mode is Mode.ARMED and self.grammar.armed_at is not None else None),
            rejected_odom=self.gate.total_refused,
        )


def replay(agent: "RobotAgent | SwarmKernel", events: GestureLog) -> None:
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
    inbox = bus.subscribe({keys.gesture: GestureEvent, keys.estop: GestureEvent, wire.odom_key(me): wire.odom_decoder})
    applied = await fetch_log(bus, keys, join_timeout_s, me)  # what this agent has applied
    replay(agent, applied)
    if len(applied):
        log.info("robot %d joined late: replayed the gesture log, now %s, cohesion step %d", me, agent.mode.value, agent.cohesion_step)
        agent.last_cause = "joined"
    intake = GestureIntake(bus, keys, clock, applied, join_timeout_s, me)
    last_published, published_at = None, -float("inf")  # (times on the run's clock)

    def publish_state() -> None:
        """On every change of mode or cohesion; a new refusal count at most once a second."""
        nonlocal last_published, published_at
        key = (agent.mode, agent.cohesion_step, agent.spacing)
        refusals_changed = agent.gate.total_refused != (last_published[3] if last_published else 0)
        if key != (last_published or (None,))[:3] or refusals_changed and clock.now() - published_at >= 1.0:
            last_published, published_at = (*key, agent.gate.total_refused), clock.now()
            bus.put(keys.state(me), agent.state(clock.now()))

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
                bus.stats.invalid[key] += 1  # odometry for somebody else on my key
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
