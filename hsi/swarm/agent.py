"""One robot agent: grammar -> cohesion -> waypoints -> controller, wired to the bus.

Every robot runs its own agent and never talks to the others: it listens to the operator's
gestures and its own odometry, and publishes its own velocity commands and state. `RobotAgent`
holds the logic and does no I/O; `run_agent` is the coroutine that connects it to a `Bus`.
"""

from __future__ import annotations

import asyncio
import logging

from hsi.clock import Clock
from hsi.config import AgentParams
from hsi.messages import CmdVel, GestureEvent, Mode, Odom, RobotState
from hsi.swarm import cohesion, grammar
from hsi.swarm.controller import unicycle
from hsi.swarm.waypoints import Point, advance, waypoints
from hsi.transport import Bus, Keys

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
        self.index = 0
        self.stale = False
        self.last_cause = "start"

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

    def on_odom(self, odom: Odom) -> tuple[float, float]:
        """New odometry: returns the (v, omega) command to send."""
        self.pose, self.odom_stamp = (odom.x, odom.y, odom.theta), odom.stamp
        if self.seq.mode is not Mode.MOVING or self.done:
            return 0.0, 0.0
        self.index = advance(self.index, odom.x, odom.y, self.path, self.p.controller.accept_radius)
        if self.done:
            self.last_cause = "goal"
            return 0.0, 0.0
        return self.control(self.pose, self.path[self.index])

    def state(self, stamp: float) -> RobotState:
        x, y, _ = self.pose or (self.p.start_x, self.path[0][1], 0.0)
        return RobotState(
            robot=self.p.robot, stamp=stamp, mode=self.mode, cohesion_step=self.cohesion_step,
            spacing=self.spacing, waypoint=min(self.index, len(self.path) - 1), x=x, y=y, cause=self.last_cause,
        )


async def run_agent(bus: Bus, keys: Keys, params: AgentParams, clock: Clock) -> None:
    """The agent's coroutine: runs until cancelled."""
    agent = RobotAgent(params)
    me = params.robot
    inbox = bus.subscribe({keys.gesture: GestureEvent, keys.odom(me): Odom})
    last_published = None

    def publish_state() -> None:
        nonlocal last_published
        key = (agent.mode, agent.cohesion_step, agent.spacing)
        if key != last_published:
            last_published = key
            bus.put(keys.state(me), agent.state(clock.now()))

    try:
        publish_state()
        while True:
            try:
                async with asyncio.timeout(params.controller.stale_odom_s / 2):
                    key, msg = await inbox.get()
            except TimeoutError:  # nothing heard for a while: maybe odometry went stale
                if agent.on_tick(clock.now()) and agent.stale:
                    bus.put(keys.cmd_vel(me), CmdVel(robot=me, stamp=clock.now(), v=0.0, omega=0.0))
                publish_state()
                continue
            if isinstance(msg, GestureEvent):
                agent.on_gesture(msg.gesture, clock.now())
            elif msg.robot != me:
                bus.stats.invalid[key] += 1  # odometry for somebody else on my key
                continue
            else:
                v, omega = agent.on_odom(msg)
                bus.put(keys.cmd_vel(me), CmdVel(robot=me, stamp=msg.stamp, v=v, omega=omega))
            agent.on_tick(clock.now())
            publish_state()
    finally:
        inbox.close()
