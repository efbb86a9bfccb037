"""One robot's driver of the decision core: its process on its own keys of the bus.

Every robot runs its own agent and never talks to the others: it listens to the operator's
gestures (or, with onboard perception, its own eyes and the swarm's agreement), the emergency
stop and the console's Resume, its own odometry and (with its safety filter, the default) its own
laser scan, and publishes its own velocity commands and state. Its decisions are the swarm's
decision core (`hsi.swarm.core.SwarmCore`) of one row, held as one robot's numbers
(`hsi.swarm.rows.ONE`); `run_agent` feeds it one message at a time and sends what it answers
(the vectorised kernel, `hsi.swarm.kernel`, is the other driver of the same core, for N robots on
the batch keys). The rules, the emergency stop's among them, are the core's; what is here is the
bus: subscriptions, repeats and gaps of the gesture events, the late joiner's replay, the
operator's grammar in the secure profile, the agreement's gossip.

What it hears may be hostile or broken: odometry that the robot cannot have produced (a jump
faster than it can drive, a stamp from the future or long past, a pose outside the arena) is
refused by the core's plausibility gate (`hsi.swarm.plausible`), counted, and said in its state
(``rejected_odom``); a flood of gestures neither grows its memory (the log of applied events is
bounded) nor stalls it (a gap in an operator's sequence is fetched from the log at most once a
second); any message on ``Keys.estop`` stops it, whatever the grammar's stop gesture is.
"""

from __future__ import annotations

import asyncio
import json
import logging

from hsi.clock import Clock
from hsi.config import AgentParams
from hsi.messages import Certificate, CmdVel, Decision, GestureEvent, Gossip, Override, RobotState, Scan, Vote
from hsi.swarm.core import MODES, SwarmCore
from hsi.swarm.gesture_log import GestureLog
from hsi.swarm.override_log import OverrideLog
from hsi.swarm.plausible import Limits
from hsi.swarm.rows import ONE
from hsi.transport import Bus, Keys
from hsi.transport.base import READY
from hsi.transport.wire import NativeWire, Wire

log = logging.getLogger("hsi.agent")


def replay(core: SwarmCore, events: GestureLog, overrides: OverrideLog | None = None) -> None:
    """Bring a late or restarted robot (or kernel) up to date: the operator's events and the
    consoles' e-stops and Resumes so far, oldest first (at one instant a gesture before an
    override, as `hsi.swarm.goal.PlannedGoal.follow` orders them), through its own grammar."""
    for t, is_override, what in in_time_order([(e.stamp, e.gesture) for e in events.in_order()], overrides):
        if not is_override:
            core.on_gesture(what, t)
        elif what == "stop":
            core.on_estop(t)
        else:
            core.on_resume(t)


def in_time_order(entries: list[tuple[float, object]], overrides: OverrideLog | None) -> list[tuple[float, int, object]]:
    """``entries`` (``(stamp, what)``: gestures, or decisions) and the overrides, as ``(stamp, 0,
    what)`` and ``(stamp, 1, "stop" | "resume")``, oldest first; at one instant an entry before an
    override, and the entries in their given order (a stable sort)."""
    timeline = [(t, 0, what) for t, what in entries]
    timeline += [(o.stamp, 1, kind) for kind, o in (overrides.in_order() if overrides is not None else ())]
    return sorted(timeline, key=lambda e: e[:2])


SEEN = "local/seen"
"""The inbox key of the robot's own eyes (no bus carries it): `Eyesight.seen` puts sightings there."""


class Eyesight:
    """The link from a robot's own eyes to its agent (onboard perception): the eyes call `seen`
    for each gesture their filter emits; the agent takes it as its sighting. ``fault``: what
    `hsi.swarm.faults` injected into this robot, for its state."""

    def __init__(self, fault: str = "") -> None:
        self.fault = fault
        self._sink = None

    def seen(self, gesture: str, stamp: float, confidence: float) -> None:
        if self._sink is not None:
            self._sink(Vote(kind="obs", robot=0, stamp=stamp, gesture=gesture, confidence=confidence))


async def fetch_certificates(bus: Bus, keys: Keys, timeout_s: float, robot: int) -> list[Certificate]:
    """The decisions every robot that answers within ``timeout_s`` holds (malformed replies ignored)."""
    certs, bad = [], 0
    for payload in await bus.query(keys.decisions("*"), timeout_s):
        try:
            certs += [Certificate.model_validate(c) for c in json.loads(payload)]
        except (ValueError, TypeError, RecursionError):
            bad += 1
    if bad:
        log.warning("robot %d: ignored %d malformed decision logs", robot, bad)
    return certs


async def fetch_log(bus: Bus, keys: Keys, timeout_s: float, robot: int) -> GestureLog:
    """The gesture log of every operator that answers within ``timeout_s`` (empty if none)."""
    served, bad = GestureLog.from_replies(await bus.query(keys.gesture_log, timeout_s))
    if bad:
        log.warning("robot %d: ignored %d malformed gesture log replies", robot, bad)
    return served


async def fetch_overrides(bus: Bus, keys: Keys, timeout_s: float, robot: int) -> OverrideLog:
    """The override logs of every console and every robot that answer within ``timeout_s``,
    merged (empty if none): the robots' keep an e-stop known when no console is up any more."""
    consoles, robots = await asyncio.gather(bus.query(keys.override_log, timeout_s), bus.query(keys.overrides("*"), timeout_s))
    served, bad = OverrideLog.from_replies(consoles + robots)
    if bad:
        log.warning("robot %d: ignored %d malformed override log replies", robot, bad)
    return served


async def fetch_history(bus: Bus, keys: Keys, timeout_s: float, robot: int) -> tuple[GestureLog, OverrideLog]:
    """What a robot that starts replays: the gesture log and the override log, asked at once."""
    gestures, overrides = await asyncio.gather(fetch_log(bus, keys, timeout_s, robot), fetch_overrides(bus, keys, timeout_s, robot))
    return gestures, overrides


GRAMMAR_ASK_S = 2.0
"""s (the run's clock) between two questions for the operator's grammar, until it answers."""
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


MAX_RESUMERS = 256
"""Senders of the Resume whose newest override an agent remembers (beyond, the oldest is forgotten)."""


class GestureIntake:
    """What an agent does with each gesture event it hears, before its grammar sees it: a repeat
    (or an event replayed already) is dropped; a gap in an operator's sequence is fetched from
    the gesture log, at most once every `FETCH_EVERY_S` of the run's clock; the log of applied
    events stays `bounded`. And a repeated Resume is dropped (`new_resume`). Shared by
    `run_agent` and the vectorised kernel's coroutine."""

    def __init__(self, bus: Bus, keys: Keys, clock: Clock, applied: GestureLog, timeout_s: float, robot: int) -> None:
        self.bus, self.keys, self.clock, self.applied = bus, keys, clock, applied
        self.timeout_s, self.robot = timeout_s, robot
        self.next_fetch = -float("inf")
        self.resumed: dict[str, int] = {}  # sender -> its newest Resume's seq

    def replayed(self, overrides: OverrideLog) -> None:
        """The Resumes of a replayed override log count as heard (their repeats are dropped)."""
        for kind, msg in overrides.in_order():
            if kind == "resume":
                self.new_resume(msg)

    def new_resume(self, msg: Override) -> bool:
        """Whether a Resume is newer than any of its sender's (its repeats, sent in case one is
        lost, must not restart robots stopped since). An e-stop needs no such check: a stop
        again is a stop."""
        if msg.seq <= self.resumed.get(msg.source, -1):
            return False
        if msg.source not in self.resumed and len(self.resumed) >= MAX_RESUMERS:
            self.resumed.pop(next(iter(self.resumed)))
        self.resumed[msg.source] = msg.seq
        return True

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
    limits: Limits | None = None, eyesight: Eyesight | None = None, seed: int = 0, check_grammar: bool = False,
) -> None:
    """The agent's coroutine: runs until cancelled.

    It declares its presence, subscribes, then asks the operator for the gestures shown so far
    (``hsi/gesture/log``) and replays them through its own grammar, so a robot that joins late
    or restarts holds the same mode and cohesion as the others. ``wire`` chooses the odometry
    and command keys and encodings (ours, or a ROS 2 robot's through zenoh-bridge-ros2dds);
    ``limits`` what its odometry may plausibly say (`hsi.swarm.plausible`; default: the robot's
    top speed and the stamps, no arena).

    With onboard perception (``params.perception.mode``) it hears no operator: ``eyesight``
    brings what its own eyes saw, and its commands are the swarm's agreement
    (`hsi.swarm.onboard`, `hsi.swarm.consensus`) on the robots' votes (``hsi/robot/*/vote``);
    a robot that starts late fetches the decisions so far (``hsi/robot/*/decisions``). The
    emergency stop (``hsi/estop``) and the Resume (``hsi/resume``) reach it in both
    perceptions, outside the agreement (`SwarmCore.on_estop`, `SwarmCore.on_resume`).

    ``check_grammar`` (the secure profile): it asks the operator which grammar it commands with
    (``hsi/grammar``, which only the operator's certificate may serve) until it answers; with
    another grammar than its own the robot holds still, applies no gesture and says why in its
    state (cause ``grammar``).
    """
    core = SwarmCore([params], limits, ONE)
    me = params.robot
    wire = wire or NativeWire(keys)
    perception = params.perception.mode
    onboard = perception == "onboard"
    agreement, vote, faulty = None, None, ""  # (onboard: the agreement, what its eyes saw last, its injected fault)
    if onboard:
        from hsi.swarm.onboard import Agreement  # (central perception never loads it)

        eyesight = eyesight or Eyesight()
        faulty = eyesight.fault
        agreement = Agreement(me, params.count, params.perception, fault=eyesight.fault, seed=seed)
        bus.serve(keys.decisions(me), lambda: json.dumps([c.model_dump(mode="json") for c in agreement.certificates()]).encode())

    def state(now: float) -> RobotState:
        st = core.state(0, now)
        return st if not onboard else st.model_copy(update={"perception": perception, "vote": vote, "faulty": faulty})

    def decision(now: float, seen: float, *, rnd: int = 0, voters: tuple[int, ...] = ()) -> Decision:
        """The latest command applied, as the robot says it."""
        return Decision(robot=me, stamp=now, height=len(core.applied) - 1, gesture=core.applied[-1], seen=seen,
                        round=rnd, voters=list(voters), perception=perception)

    bus.declare_presence(keys.alive("robot", me))
    bus.serve(keys.state(me), lambda: state(clock.now()).encode())  # for `hsi status`: read only
    topics = {keys.estop: Override, keys.resume: Override, wire.odom_key(me): wire.odom_decoder}
    topics |= {keys.vote("*"): Gossip} if onboard else {keys.gesture: GestureEvent}
    if params.controller.safety.enabled:  # its own laser scanner, for the safety filter
        topics[wire.scan_key(me)] = wire.scan_decoder
    inbox = bus.subscribe(topics, maxsize=1024 if not onboard else 4 * params.count + 1024)
    if onboard:
        eyesight._sink = lambda sighting: inbox.offer(SEEN, sighting, READY)
        applied = GestureLog()
        certificates, overrides = await asyncio.gather(fetch_certificates(bus, keys, join_timeout_s, me),
                                                       fetch_overrides(bus, keys, join_timeout_s, me))
        if check_grammar:  # (as below)
            overrides = overrides.stops()
        if taken := agreement.adopt(certificates, clock.now()):
            log.info("robot %d joined late: took %d decisions of the swarm", me, taken)
        # the decisions taken and the consoles' overrides, in time order (as `replay`; applied
        # now, as the agreement's decisions always are)
        for _, is_override, what in in_time_order([(d.seen, d) for d in agreement.take_decided()], overrides):
            now = clock.now()
            if not is_override:
                core.on_gesture(what.gesture, now)
                bus.put(keys.decision(me), decision(now, what.seen, rnd=what.round, voters=what.voters))
            else:
                (core.on_estop if what == "stop" else core.on_resume)(now)
        if len(overrides):
            core.note("joined")
    else:
        applied, overrides = await fetch_history(bus, keys, join_timeout_s, me)  # what this agent has applied
        if check_grammar:  # the secure profile: a console may stop a robot, never start it (its log's Resumes are not taken)
            overrides = overrides.stops()
        replay(core, applied, overrides)
        if len(applied) or len(overrides):
            log.info("robot %d joined late: replayed the gesture log (%d) and the overrides (%d), now %s, cohesion step %d", me,
                     len(applied), len(overrides), MODES[core.modes].value, core.cohesion_step)
            core.note("joined")
    intake = GestureIntake(bus, keys, clock, applied, join_timeout_s, me)
    intake.replayed(overrides)
    # the e-stops and Resumes it knows of, served for a peer that restarts from the first one on
    # (a swarm never stopped asks nobody: no robot serves)
    heard = overrides

    def hear(kind: str, msg: Override) -> None:
        if heard.add(kind, msg) and len(heard) == 1:
            bus.serve(keys.overrides(me), lambda: heard.served)

    if len(heard):
        bus.serve(keys.overrides(me), lambda: heard.served)
    own = params.grammar.digest
    swarm_grammar: str | None = None  # the operator's, once it answered (check_grammar)

    async def ask_grammar() -> None:
        """The operator's grammar, asked every `GRAMMAR_ASK_S` until it answers (a task of its
        own: the agent does not wait for the answer)."""
        nonlocal swarm_grammar
        while swarm_grammar is None:
            for payload in await bus.query(keys.grammar, timeout_s=join_timeout_s):
                try:
                    digest = json.loads(payload)["digest"]
                except (ValueError, TypeError, KeyError):
                    bus.stats.invalid[keys.grammar] += 1
                    continue
                if isinstance(digest, str):
                    swarm_grammar = digest[:16]
            if swarm_grammar is None:
                await clock.sleep_until(clock.now() + GRAMMAR_ASK_S)
        if refused():
            log.warning("robot %d: its grammar %s is not the operator's %s: holding still", me, own, swarm_grammar)
            core.note("grammar")
            command(clock.now(), 0.0, 0.0)
            bus.put(keys.state(me), state(clock.now()))

    def refused() -> bool:
        return swarm_grammar is not None and swarm_grammar != own

    def publish_state(force: bool = False) -> None:
        """When the core says it is due (`SwarmCore.due`), or when a command was applied."""
        if core.due(now := clock.now()) or force:
            bus.put(keys.state(me), state(now))

    def command(stamp: float, v: float, omega: float) -> None:
        bus.put(wire.cmd_vel_key(me), CmdVel(robot=me, stamp=stamp, v=v, omega=omega), wire.cmd_vel_encoder)

    def tick(now: float) -> None:
        """Time passing (`SwarmCore.on_tick`): a robot gone stale is sent a stop."""
        if core.on_tick(now)[1]:
            command(now, 0.0, 0.0)

    def where() -> tuple[float, float] | None:
        return (core.x, core.y) if core.has_pose else None

    def agree(now: float) -> bool:
        """The agreement's step: decisions applied in order; its gossip sent. True when one was applied."""
        agreement.tick(now)
        decided = False
        for d in agreement.take_decided():
            core.on_gesture(d.gesture, now)
            bus.put(keys.decision(me), decision(now, d.seen, rnd=d.round, voters=d.voters))
            decided = True
        if (g := agreement.gossip(now, where())) is not None:
            bus.put(keys.vote(me), g)
        return decided

    asking = asyncio.create_task(ask_grammar(), name=f"grammar-{me}") if check_grammar else None
    try:
        publish_state()
        while True:
            applied_now = False
            try:
                key, msg = await inbox.get(timeout_s=params.controller.stale_odom_s / 2)
            except TimeoutError:  # nothing heard for a while: maybe odometry went stale
                tick(clock.now())
                publish_state(agreement is not None and agree(clock.now()))
                continue
            if key == keys.estop:  # whatever it says: stop
                hear("stop", msg)
                if core.on_estop(now := clock.now()):
                    command(now, 0.0, 0.0)
            elif key == keys.resume:
                hear("resume", msg)
                if intake.new_resume(msg) and not refused():  # (another grammar than the operator's: still)
                    core.on_resume(clock.now())
            elif key == SEEN:
                vote = msg.gesture if msg.gesture != "None" else vote
                agreement.observe(msg.gesture, msg.stamp, msg.confidence, clock.now())
            elif isinstance(msg, Gossip):
                if msg.robot != me and keys.robot_of(key) == msg.robot:
                    agreement.hear(msg, clock.now(), where())
                elif msg.robot != me:
                    bus.stats.invalid[key] += 1  # somebody's gossip on another robot's key
            elif isinstance(msg, GestureEvent):
                if (events := await intake.take(msg)) is None or refused():
                    continue  # replayed already, or a repeat; or another grammar than the operator's
                for event in events:
                    core.on_gesture(event.gesture, clock.now())
                    if params.perception.decisions_on_bus:
                        bus.put(keys.decision(me), decision(clock.now(), event.stamp))
            elif msg.robot != me:
                bus.stats.invalid[key] += 1  # odometry or a scan for somebody else on my key
                continue
            elif isinstance(msg, Scan):
                if not core.on_scan(True, msg.array, msg.stamp, msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max):
                    bus.stats.invalid[key] += 1  # not this robot's scanner (another beam count)
                    continue
            else:
                admitted, v, omega = core.on_odom(True, msg.x, msg.y, msg.theta, msg.stamp, clock.now())
                if not admitted:
                    gate = core.safety.gate
                    if gate.total_refused == 1 or gate.total_refused % 1000 == 0:
                        log.warning("robot %d: refused implausible odometry (%s), %d so far", me,
                                    ", ".join(f"{r.value} {n}" for r, n in gate.refused_of(0).items()), gate.total_refused)
                elif refused():  # another grammar than the operator's: still
                    command(msg.stamp, 0.0, 0.0)
                else:
                    command(msg.stamp, float(v), float(omega))
            if agreement is not None:
                applied_now = agree(clock.now()) or applied_now
            tick(clock.now())  # (also when only junk arrives)
            publish_state(applied_now)
    finally:
        if asking is not None:
            asking.cancel()
        inbox.close()
