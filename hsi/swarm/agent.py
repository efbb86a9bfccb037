"""One robot agent: grammar -> cohesion -> waypoints -> controller, wired to the bus.

Every robot runs its own agent and never talks to the others: it listens to the operator's
gestures and its own odometry, and publishes its own velocity commands and state. `RobotAgent`
holds the logic and does no I/O; `run_agent` is the coroutine that connects it to a `Bus`.
"""

from __future__ import annotations

import json
import logging

from hsi.clock import Clock
from hsi.config import AgentParams
from hsi.messages import CmdVel, GestureEvent, Mode, Odom, RobotState
from hsi.swarm import cohesion, grammar
from hsi.swarm.controller import unicycle
from hsi.swarm.predict import CommandHistory
from hsi.swarm.waypoints import Point, advance, waypoints
from hsi.transport import Bus, Keys
from hsi.transport.wire import NativeWire, Wire

log = logging.getLogger("hsi.agent")


class RobotAgent:
    """The decision logic of one robot. Feed it gestures and odometry; it answers commands."""

    def __init__(self, params: AgentParams) -> None:
        self.p = params
        c = params.controller
        self.control = unicycle(c.v0, c.kp, c.max_v, c.max_omega, c.slow_turns)
        self.seq = grammar.Sequence()
        self.spacing = params.spacing
        self.cohesion_step = 0
        self.pose: tuple[float, float, float] | None = None
        self.odom_stamp: float | None = None
        self.path: list[Point] = self._plan(params.start_x)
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
        return self.seq.mode

    def _plan(self, x_from: float) -> list[Point]:
        y_n = cohesion.lateral_target(self.p.rank, self.p.centre_y, self.spacing)
        return waypoints(x_from, y_n, self.p.goal_x, self.p.controller.waypoints)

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
                    self.path, self.index = self._plan(self.pose[0] if self.pose else self.p.start_x), 0
        return True

    def on_gesture(self, gesture: str, now: float) -> bool:
        """Apply one gesture event; True when the state changed."""
        if self.done:
            return False
        self.seq, action = grammar.on_gesture(self.seq, gesture, now)
        return self._apply(action, gesture)

    def on_tick(self, now: float) -> bool:
        """Time passing: an armed behaviour may expire, odometry may go stale."""
        self.seq, action = grammar.on_tick(self.seq, now, self.p.controller.arm_timeout_s)
        changed = self._apply(action, "timeout")
        stale = self.odom_stamp is None or now - self.odom_stamp > self.p.controller.stale_odom_s
        if stale != self.stale and self.pose is not None:
            self.stale, self.last_cause, changed = stale, "odom stale" if stale else "odom back", True
        return changed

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
        if self.seq.mode is not Mode.MOVING or self.done:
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
        x, y, _ = self.pose or (self.p.start_x, self.path[0][1], 0.0)
        return RobotState(
            robot=self.p.robot, stamp=stamp, mode=self.mode, cohesion_step=self.cohesion_step,
            spacing=self.spacing, waypoint=min(self.index, len(self.path) - 1), x=x, y=y, cause=self.last_cause,
        )


def replay(agent: RobotAgent, log_replies: list[bytes]) -> dict[str, int]:
    """Bring a late or restarted agent up to date with the operator's gesture log.

    Returns the last sequence number replayed per operator (so live duplicates are skipped).
    A malformed log is ignored: the agent then starts from scratch, stopped, which is safe.
    """
    seen: dict[str, int] = {}
    events: list[GestureEvent] = []
    for payload in log_replies:
        try:
            events.extend(GestureEvent.model_validate(e) for e in json.loads(payload))
        except (ValueError, TypeError) as e:
            log.warning("robot %d: ignoring a malformed gesture log (%s)", agent.p.robot, e)
    for ev in sorted(events, key=lambda e: e.stamp):
        if ev.seq > seen.get(ev.source, -1):
            agent.seq, action = grammar.on_gesture(agent.seq, ev.gesture, ev.stamp)
            agent._apply(action, ev.gesture)
            seen[ev.source] = ev.seq
    return seen


async def missing_events(bus: Bus, keys: Keys, source: str, after: int, before: int, timeout_s: float) -> list[GestureEvent]:
    """The operator's events with ``after < seq < before``, from its log (empty if unreachable)."""
    found: dict[int, GestureEvent] = {}
    for payload in await bus.query(keys.gesture_log, timeout_s):
        try:
            for e in json.loads(payload):
                ev = GestureEvent.model_validate(e)
                if ev.source == source and after < ev.seq < before:
                    found[ev.seq] = ev
        except (ValueError, TypeError):
            continue
    if len(found) < before - after - 1:
        log.warning("lost gesture events %d..%d from %s and could not fetch them all", after + 1, before - 1, source)
    return [found[s] for s in sorted(found)]


async def run_agent(
    bus: Bus, keys: Keys, params: AgentParams, clock: Clock, *, wire: Wire | None = None, join_timeout_s: float = 1.0
) -> None:
    """The agent's coroutine: runs until cancelled.

    It declares its presence, subscribes, then asks the operator for the gestures shown so far
    (``hsi/gesture/log``) and replays them through its own grammar, so a robot that joins late
    or restarts holds the same mode and cohesion as the others. ``wire`` chooses the odometry
    and command keys and encodings (ours, or a ROS 2 robot's through zenoh-bridge-ros2dds).
    """
    agent = RobotAgent(params)
    me = params.robot
    wire = wire or NativeWire(keys)
    bus.declare_presence(keys.alive("robot", me))
    bus.serve(keys.state(me), lambda: agent.state(clock.now()).encode())  # for `hsi status`: read only
    inbox = bus.subscribe({keys.gesture: GestureEvent, wire.odom_key(me): wire.odom_decoder})
    seen = replay(agent, await bus.query(keys.gesture_log, join_timeout_s))
    if seen:
        log.info("robot %d joined late: replayed the gesture log, now %s, cohesion step %d", me, agent.mode.value, agent.cohesion_step)
        agent.last_cause = "joined"
    last_published = None

    def publish_state() -> None:
        nonlocal last_published
        key = (agent.mode, agent.cohesion_step, agent.spacing)
        if key != last_published:
            last_published = key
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
            if isinstance(msg, GestureEvent):
                last = seen.get(msg.source, -1)
                if msg.seq <= last:
                    continue  # replayed already, or a repeat
                if msg.seq > last + 1 and last >= 0:  # lost some: fetch them, apply in order
                    for missed in await missing_events(bus, keys, msg.source, last, msg.seq, join_timeout_s):
                        agent.on_gesture(missed.gesture, clock.now())
                seen[msg.source] = msg.seq
                agent.on_gesture(msg.gesture, clock.now())
            elif msg.robot != me:
                bus.stats.invalid[key] += 1  # odometry for somebody else on my key
                continue
            else:
                command(msg.stamp, *agent.on_odom(msg, clock.now()))
            agent.on_tick(clock.now())
            publish_state()
    finally:
        inbox.close()
