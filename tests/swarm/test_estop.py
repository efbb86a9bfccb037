"""The emergency stop and the console's Resume are the decision core's own inputs, not gestures:
they stop and restart every robot whatever the grammar's stop and resume gestures are. Here under
a grammar that stops on Ok and resumes on L, and whose rules begin with Palm (the gesture the
e-stop used to be turned into, which under this grammar stops nobody): in the core (one robot's
numbers and N robots' arrays), through the agents and the kernel on a real bus (memory and
zenoh), and with onboard perception, where the Resume used to reach no robot."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from hsi.clock import WallClock
from hsi.config import AgentParams, load_world, with_grammar, with_perception, with_safety
from hsi.grammar_file import parse
from hsi.messages import CmdVel, CmdVelBatch, GestureEvent, Mode, Override, RobotState
from hsi.swarm.agent import Eyesight, GestureIntake, replay, run_agent
from hsi.swarm.core import MODES, SwarmCore
from hsi.swarm.gesture_log import GestureLog
from hsi.swarm.kernel import run_kernel
from hsi.swarm.override_log import OverrideLog
from hsi.transport import Keys
from tests.swarm.test_kernel import one_robot
from tests.waiting import reached, stopped, until

OK_STOPS = parse({"name": "ok-stops", "stop": "Ok", "resume": "L", "arm_timeout_s": 5.0, "rule": [
    {"sequence": ["Palm", "C"], "behaviour": "cohesion", "direction": "closer"},
    {"sequence": ["Palm", "Fist"], "behaviour": "cohesion", "direction": "farther"}]}, "ok-stops")
KEYS = Keys()


def world(perception: str = "central"):
    """testbed3's three robots under `OK_STOPS`, no safety filter (no scans needed to move)."""
    return with_perception(with_safety(with_grammar(load_world("testbed3"), OK_STOPS), False), perception)


def params(perception: str = "central") -> list[AgentParams]:
    cfg = world(perception)
    return [AgentParams.from_world(cfg, i) for i in range(cfg.swarm.count)]


# -- in the core ------------------------------------------------------------------------------


class Swarm:
    """testbed3's three robots as three cores of one robot (`ONE`, the agents') or one of three (`MANY`, the kernel's)."""

    def __init__(self, many: bool) -> None:
        ps = params()
        self.cores = [SwarmCore(ps)] if many else [one_robot(p) for p in ps]

    def __getattr__(self, name):  # one input to every core; what they answer, per robot
        def call(*args):
            return [bool(r) for c in self.cores for r in np.atleast_1d(getattr(c, name)(*args))]
        return call

    def modes(self) -> list[Mode]:
        return [MODES[int(m)] for c in self.cores for m in np.atleast_1d(c.modes)]

    def causes(self) -> list[str]:
        return [str(x) for c in self.cores for x in np.atleast_1d(c.cause)]


@pytest.mark.parametrize("many", [False, True], ids=["one robot each", "N robots"])
def test_the_estop_stops_every_robot_whatever_the_grammars_stop_gesture(many):
    s = Swarm(many)
    s.on_gesture("L", 1.0)  # this grammar's resume
    assert s.modes() == [Mode.MOVING] * 3
    s.on_gesture("Palm", 2.0)  # not this grammar's stop: a rule's first gesture, which a moving robot does not take
    assert s.modes() == [Mode.MOVING] * 3
    assert s.on_estop(3.0) == [True] * 3  # every robot to be sent a stop now
    assert s.modes() == [Mode.STOPPED] * 3 and s.causes() == ["estop"] * 3
    assert all(c.applied == ["L", "Palm"] for c in s.cores)  # no command of the sequence
    assert s.on_resume(4.0) == [True] * 3
    assert s.modes() == [Mode.MOVING] * 3 and s.causes() == ["resume"] * 3
    assert s.on_resume(4.5) == [False] * 3  # moving already: nothing to do
    s.on_gesture("Ok", 5.0)  # the grammar's own stop still stops
    assert s.modes() == [Mode.STOPPED] * 3


@pytest.mark.parametrize("many", [False, True], ids=["one robot each", "N robots"])
def test_the_estop_forgets_a_sequence_begun(many):
    s = Swarm(many)
    s.on_gesture("Palm", 1.0)  # stopped: the sequence Palm C begins
    assert s.modes() == [Mode.ARMED] * 3
    s.on_estop(1.5)
    assert s.modes() == [Mode.STOPPED] * 3
    s.on_gesture("C", 2.0)  # would have completed Palm C: forgotten
    assert [c.state(r, 2.0).cohesion_step for c in s.cores for r in range(c.n)] == [0] * 3


def test_a_repeated_resume_does_not_restart_robots_stopped_since():
    """The console sends each Resume three times (a lost packet must not lose it); a repeat that
    comes after the grammar's stop must not undo it. An e-stop needs no such check."""
    intake = GestureIntake(None, KEYS, WallClock(), GestureLog(), 0.1, 0)
    first = Override(stamp=1.0, seq=0, source="console-a")
    assert intake.new_resume(first) and not intake.new_resume(first)
    assert intake.new_resume(Override(stamp=2.0, seq=1, source="console-a"))
    assert intake.new_resume(Override(stamp=2.0, seq=0, source="console-b"))  # another console counts its own


@pytest.mark.parametrize("many", [False, True], ids=["one robot each", "N robots"])
@pytest.mark.parametrize("told, mode", [
    ([(1.0, "L"), (2.0, "stop")], Mode.STOPPED),  # restarted during an e-stop: it holds still
    ([(1.0, "stop"), (2.0, "L")], Mode.MOVING),  # the grammar's resume after it
    ([(1.0, "L"), (2.0, "stop"), (3.0, "resume")], Mode.MOVING),
    ([(2.0, "stop"), (1.0, "L")], Mode.STOPPED),  # in time order, not the order told
    ([(1.0, "stop"), (1.0, "L")], Mode.STOPPED),  # at one instant the gesture first (as the goal's plan)
], ids=["resumed, stopped", "stopped, resumed by gesture", "stopped, Resume", "told out of order", "one instant"])
def test_a_restarted_robot_replays_the_gestures_and_the_overrides_in_time_order(many, told, mode):
    s = Swarm(many)
    gestures, overrides = GestureLog(), OverrideLog()
    for seq, (t, what) in enumerate(told):
        if what in ("stop", "resume"):
            overrides.add(what, Override(stamp=t, seq=seq, source="console-a"))
        else:
            gestures.add(GestureEvent(gesture=what, stamp=t, seq=seq, source="op"))
    for core in s.cores:
        replay(core, gestures, overrides)
    assert s.modes() == [mode] * 3


# -- through the drivers, on a real bus -------------------------------------------------------


class Watch:
    """Every robot's newest state and the commands heard, on a bus of its own."""

    def __init__(self, bus, n: int) -> None:
        self.n, self.states, self.stops = n, {}, set()
        self.inbox = bus.subscribe({KEYS.state("*"): RobotState, KEYS.cmd_vel("*"): CmdVel, KEYS.cmd_vel_batch: CmdVelBatch},
                                   maxsize=1 << 12)

    def poll(self) -> None:
        while (item := self.inbox.get_nowait()) is not None:
            msg = item[1]
            if isinstance(msg, RobotState):
                self.states[msg.robot] = msg
            elif isinstance(msg, CmdVel):
                self.stops |= {msg.robot} if msg.v == 0.0 and msg.omega == 0.0 else set()
            else:
                self.stops |= {r for r, v, w in zip(msg.robot, msg.v, msg.omega) if v == 0.0 and w == 0.0}

    async def all(self, mode: Mode, cause: str | None, what: str) -> None:
        def there():
            self.poll()
            return len(self.states) == self.n and all(st.mode is mode and cause in (None, st.cause) for st in self.states.values())
        await until(there, 15, what)


class Drivers:
    """The robots of ``ps`` on buses of their own: one agent each, or one kernel for all."""

    def __init__(self, open_bus, clock, ps: list[AgentParams], kernel: bool, sights=None) -> None:
        self.buses = [open_bus() for _ in ([0] if kernel else ps)]
        self.tasks = [asyncio.create_task(run_kernel(self.buses[0], KEYS, ps, clock, join_timeout_s=0.2), name="kernel")] if kernel \
            else [asyncio.create_task(run_agent(b, KEYS, p, clock, join_timeout_s=0.2, eyesight=None if sights is None else sights[i]),
                                      name=f"agent-{i}") for i, (b, p) in enumerate(zip(self.buses, ps))]

    async def hear(self, *publishers) -> None:
        """Until every robot's subscriptions have reached each of ``publishers`` (zenoh: a
        publisher that knows of no subscriber drops its puts)."""
        for pub in publishers:
            for b in self.buses:
                await reached(pub, b)

    async def stop(self) -> None:
        await stopped(*self.tasks)


@pytest.mark.parametrize("kernel", [False, True], ids=["agents", "kernel"])
async def test_the_estop_and_the_resume_reach_every_robot_on_the_bus(network, kernel):
    clock = WallClock()
    async with network() as open_bus:
        watch, operator, console = Watch(open_bus(), 3), open_bus(), open_bus()
        robots = Drivers(open_bus, clock, params(), kernel)
        try:
            await watch.all(Mode.STOPPED, None, "every robot up, stopped")
            await robots.hear(operator, console)
            operator.put(KEYS.gesture, GestureEvent(gesture="L", stamp=clock.now(), seq=0, source="op"))
            await watch.all(Mode.MOVING, "L", "the grammar's resume")
            console.put(KEYS.estop, Override(stamp=clock.now(), seq=0, source="console-test"))
            await watch.all(Mode.STOPPED, "estop", "the e-stop")
            await until(lambda: watch.poll() or watch.stops == {0, 1, 2}, 10, "a stop sent to every robot")
            console.put(KEYS.resume, Override(stamp=clock.now(), seq=1, source="console-test"))
            await watch.all(Mode.MOVING, "resume", "the Resume")
        finally:
            await robots.stop()


async def test_onboard_robots_obey_the_estop_and_the_resume(network):
    """With onboard perception the robots hear no operator: the e-stop and the Resume come
    outside their agreement, and reach them as they reach central robots."""
    clock = WallClock()
    async with network() as open_bus:
        watch, console = Watch(open_bus(), 3), open_bus()
        sights = [Eyesight() for _ in range(3)]
        robots = Drivers(open_bus, clock, params("onboard"), False, sights)
        try:
            await watch.all(Mode.STOPPED, None, "every robot up, stopped")
            await robots.hear(console)
            console.put(KEYS.resume, Override(stamp=clock.now(), seq=0, source="console-test"))
            await watch.all(Mode.MOVING, "resume", "the Resume")
            assert {st.perception for st in watch.states.values()} == {"onboard"} and {st.decided for st in watch.states.values()} == {0}
            console.put(KEYS.estop, Override(stamp=clock.now(), seq=1, source="console-test"))
            await watch.all(Mode.STOPPED, "estop", "the e-stop")
        finally:
            await robots.stop()


@pytest.mark.parametrize("secure", [False, True], ids=["open", "secure"])
async def test_in_the_secure_profile_a_restarted_robot_takes_only_the_estops_of_a_consoles_log(secure):
    """There a console may stop a robot, never start it (the hub denies its Resume): a Resume in
    the override log it serves is not taken by a robot that restarts (``check_grammar``: the
    secure profile's agents); in the open profile it is."""
    from hsi.config import TransportConfig
    from hsi.transport import local_network

    async with local_network(TransportConfig(kind="memory")) as open_bus:
        console, watch = open_bus(), Watch(open_bus(), 1)
        console.serve(KEYS.override_log, OverrideLog([("resume", Override(stamp=1.0, seq=0, source="console-x"))]).encode)
        task = asyncio.create_task(run_agent(open_bus(), KEYS, params()[0], WallClock(), join_timeout_s=0.2, check_grammar=secure))
        try:
            await until(lambda: watch.poll() or 0 in watch.states, 10, "robot 0's first state, after its replay")
            assert watch.states[0].mode is (Mode.STOPPED if secure else Mode.MOVING)
        finally:
            await stopped(task)


async def test_with_no_console_up_a_restarted_robot_learns_of_the_estop_from_its_peers(network):
    """The e-stop here comes from a bus that serves no override log (a console gone since, or a
    script of yours): the robots that heard it serve what they heard (``hsi/robot/<id>/overrides``),
    and robot 0, restarted, holds still with them although the gesture log it replays says L
    (the grammar's resume); after the Resume it rejoins moving."""
    clock, ps = WallClock(), params()
    async with network() as open_bus:
        watch, operator, console = Watch(open_bus(), 3), open_bus(), open_bus()
        shown = GestureLog()
        operator.serve(KEYS.gesture_log, lambda: shown.encode())
        robots = Drivers(open_bus, clock, ps, False)
        again = None

        async def restart(what: str) -> RobotState:
            nonlocal again
            await stopped(robots.tasks[0] if again is None else again)
            watch.states.pop(0, None)
            bus = open_bus()
            again = asyncio.create_task(run_agent(bus, KEYS, ps[0], clock, join_timeout_s=1.0), name="agent-0-again")
            await until(lambda: watch.poll() or (0 in watch.states and watch.states[0].cause == "joined"), 15, what)
            await reached(console, bus)  # (what it subscribed to reaches the console's bus: the next override too)
            return watch.states[0]

        try:
            await watch.all(Mode.STOPPED, None, "every robot up, stopped")
            await robots.hear(operator, console)
            shown.add(go := GestureEvent(gesture="L", stamp=clock.now(), seq=0, source="op"))
            operator.put(KEYS.gesture, go)
            await watch.all(Mode.MOVING, "L", "the grammar's resume")
            console.put(KEYS.estop, Override(stamp=clock.now(), seq=0, source="script"))
            await watch.all(Mode.STOPPED, "estop", "the e-stop")
            assert (await restart("robot 0 up again, after the e-stop")).mode is Mode.STOPPED
            console.put(KEYS.resume, Override(stamp=clock.now(), seq=1, source="script"))
            await watch.all(Mode.MOVING, "resume", "the Resume, robot 0 too")
            assert (await restart("robot 0 up once more, after the Resume")).mode is Mode.MOVING
        finally:
            await robots.stop()
            if again is not None:
                await stopped(again)
