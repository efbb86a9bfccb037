"""A robot agent against what a hostile or broken network sends it: implausible odometry,
the emergency stop, floods of gestures with gaps, odometry for another robot on its key."""

import asyncio
import json

import pytest

from hsi.clock import WallClock
from hsi.config import AgentParams, load_world
from hsi.messages import CmdVel, GestureEvent, Mode, Odom, Override, RobotState
from hsi.swarm import agent as agent_module
from hsi.swarm.agent import run_agent
from hsi.swarm.plausible import Limits
from hsi.transport import Keys, MemoryHub
from tests.swarm.test_kernel import drive, one_robot
from tests.waiting import stopped, until

WORLD = load_world("testbed3")
K = Keys()


@pytest.fixture
def params():
    return AgentParams.from_world(WORLD, 0)


def test_the_agents_state_says_how_much_odometry_it_refused(params):
    a = one_robot(params, Limits.from_world(WORLD))
    assert drive(a, Odom(robot=0, stamp=10.0, x=0.5, y=0.65, theta=0.0), 10.0) is not None
    assert drive(a, Odom(robot=0, stamp=1e308, x=1e308, y=0.65, theta=0.0), 10.1) is None
    assert drive(a, Odom(robot=0, stamp=10.1, x=1.5, y=0.65, theta=0.0), 10.1) is None  # 1 m in 0.1 s
    assert a.state(0, 10.1).rejected_odom == 2


class ShiftedClock(WallClock):
    """The wall clock, moved on at will: a test says "one second later" without waiting one."""

    def __init__(self) -> None:
        self.offset = 0.0

    def now(self) -> float:
        return super().now() + self.offset


class Agent:
    """An agent on a memory bus, with a world's and an operator's buses beside it."""

    def __init__(self, params, served=()):
        self.clock = ShiftedClock()
        self.hub = MemoryHub()
        self.world, self.operator = self.hub.bus(), self.hub.bus()
        self.queries = 0

        def log():
            self.queries += 1
            return json.dumps([e.model_dump() for e in served]).encode()

        self.operator.serve(K.gesture_log, log)
        self.out = self.world.subscribe({K.cmd_vel(0): CmdVel, K.state(0): RobotState}, maxsize=1 << 16)
        self.me = self.hub.bus()
        self.task = asyncio.create_task(run_agent(self.me, K, params, self.clock, limits=Limits.from_world(WORLD)), name="agent-0")

    async def ready(self) -> None:
        """Until the agent has subscribed and read the log: its first state is out."""
        await until(self.out.pending, 5, "the agent's first state", poll_s=0.001)

    async def drain(self, stamp: float, x: float = 0.5, y: float = 0.65) -> list:
        """Everything the agent said about what was put before: it takes its inbox in order, so
        once it has answered a plausible odometry put last (at ``stamp``), it is done with the
        rest. That answer itself is left out."""
        self.world.put(K.odom(0), Odom(robot=0, stamp=stamp, x=x, y=y, theta=0.0))
        got = []
        async with asyncio.timeout(5):
            while True:
                while (item := self.out.get_nowait()) is not None:
                    if isinstance(item[1], CmdVel) and item[1].stamp == stamp:
                        return got
                    got.append(item[1])
                await asyncio.sleep(0.001)

    async def stop(self):
        await stopped(self.task)


async def test_implausible_odometry_gets_no_command_and_is_said_in_the_state(params):
    a = Agent(params)
    try:
        await a.ready()
        now = a.clock.now()
        a.world.put(K.gesture, GestureEvent(gesture="Peace", stamp=now, seq=0))
        a.world.put(K.odom(0), Odom(robot=0, stamp=now, x=0.5, y=0.65, theta=0.0))
        for k in range(5):
            a.world.put(K.odom(0), Odom(robot=0, stamp=1e308, x=1e308, y=1e308, theta=0.0))
        a.world.put(K.odom(0), Odom(robot=1, stamp=now + 0.05, x=0.5, y=1.25, theta=0.0))  # robot 1's, on my key
        a.world.put(K.odom(0), Odom(robot=0, stamp=now + 0.1, x=0.51, y=0.65, theta=0.0))
        got = await a.drain(now + 0.2, x=0.51)
        commands = [m for m in got if isinstance(m, CmdVel)]
        assert [c.stamp for c in commands] == [now, now + 0.1]  # answered the real ones only
        assert a.me.stats.invalid[K.odom(0)] == 1
        a.clock.offset += 1.05  # a new refusal count is published at most once a second
        a.world.put(K.odom(0), Odom(robot=0, stamp=a.clock.now(), x=9.0, y=0.65, theta=0.0))
        states = [m for m in await a.drain(a.clock.now() + 0.01, x=0.51) if isinstance(m, RobotState)]
        assert states and states[-1].rejected_odom == 6
    finally:
        await a.stop()


async def test_any_message_on_the_estop_key_stops_the_robot(params):
    a = Agent(params)
    try:
        await a.ready()
        a.world.put(K.gesture, GestureEvent(gesture="Peace", stamp=a.clock.now(), seq=0))
        assert [m.mode for m in await a.drain(a.clock.now()) if isinstance(m, RobotState)][-1] is Mode.MOVING
        a.world.put(K.estop, Override(stamp=0.0, seq=0, source="console"))  # from long ago, a stamp of another clock: stops anyway
        said = await a.drain(a.clock.now() + 0.01)
        states = [m for m in said if isinstance(m, RobotState)]
        assert states[-1].mode is Mode.STOPPED and states[-1].cause == "estop"
        assert [(c.v, c.omega) for c in said if isinstance(c, CmdVel)] == [(0.0, 0.0)]  # a stop sent at once
        a.world.put(K.gesture, GestureEvent(gesture="Peace", stamp=a.clock.now(), seq=1))
        assert [m.mode for m in await a.drain(a.clock.now() + 0.02) if isinstance(m, RobotState)][-1] is Mode.MOVING
        # an older sender's e-stop, a GestureEvent (saying Peace): stops as well
        a.world.put_bytes(K.estop, GestureEvent(gesture="Peace", stamp=0.0, seq=0, source="old").encode())
        assert [m.mode for m in await a.drain(a.clock.now() + 0.03) if isinstance(m, RobotState)][-1] is Mode.STOPPED
        assert a.me.stats.invalid[K.estop] == 0
    finally:
        await a.stop()


async def test_a_flood_of_gestures_with_gaps_neither_stalls_the_agent_nor_grows_its_log(params, monkeypatch):
    monkeypatch.setattr(agent_module, "MAX_APPLIED", 64)
    a = Agent(params)
    try:
        await a.ready()
        for i in range(2000):  # every one a gap: seq jumps by 2, from one source
            a.operator.put(K.gesture, GestureEvent(gesture="Ok", stamp=float(i), seq=2 * i + 1, source="flood"))
        now = a.clock.now()
        a.world.put(K.odom(0), Odom(robot=0, stamp=now, x=0.5, y=0.65, theta=0.0))
        got = await a.drain(now + 0.05)
        assert [m.stamp for m in got if isinstance(m, CmdVel)] == [now]  # it still follows its odometry
        assert a.queries <= 2  # the join, and at most one gap fetch within the second
    finally:
        await a.stop()


def test_the_log_of_applied_gestures_is_bounded():
    from hsi.swarm.agent import bounded
    from hsi.swarm.gesture_log import GestureLog

    log = GestureLog()
    for i in range(1000):
        log = bounded(log, 64)
        log.add(GestureEvent(gesture="Ok", stamp=float(i), seq=i, source=f"s{i % 7}"))
        assert len(log) <= 64
    newest = log.in_order()[-1]
    assert newest.seq == 999 and not log.is_new(newest)  # the newest are kept: repeats still recognised