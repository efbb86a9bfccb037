"""Robot agents with onboard perception on a real bus (memory hub and zenoh router): they agree
on what their eyes saw, and a robot that starts late fetches the decisions it missed."""

from __future__ import annotations

import asyncio

from hsi.clock import WallClock
from hsi.config import AgentParams, load_world, with_perception
from hsi.messages import RobotState
from hsi.swarm.agent import Eyesight, run_agent
from hsi.swarm.consensus import digest
from hsi.transport import Keys
from tests.waiting import stopped, until


async def states(bus, keys) -> dict[int, RobotState]:
    out = {}
    for payload in await bus.query(keys.state("*"), timeout_s=0.5):
        st = RobotState.model_validate_json(payload)
        out[st.robot] = st
    return out


async def test_robots_agree_and_a_late_robot_fetches_the_decisions(network):
    cfg = with_perception(load_world("field", robots=4), "onboard")
    keys, clock = Keys(), WallClock()
    async with network() as open_bus:
        ask = open_bus()
        sights = [Eyesight() for _ in range(4)]
        tasks = [asyncio.create_task(run_agent(open_bus(), keys, AgentParams.from_world(cfg, i), clock, eyesight=sights[i],
                                               join_timeout_s=0.5)) for i in range(3)]
        try:
            await until(lambda: all(s._sink is not None for s in sights[:3]), 10, "three agents up")
            for j, gesture in enumerate(["Peace", "Palm"]):
                for s in sights[:2]:  # two of four saw it (more than a third); robot 2 saw nothing
                    s.seen(gesture, clock.now(), 0.9)
                got: dict[int, RobotState] = {}

                async def decided(k=j + 1):
                    got.update(await states(ask, keys))
                    return len(got) == 3 and all(st.decided == k for st in got.values())

                await until(decided, 20, f"three robots deciding {gesture}", poll_s=0.02)
            assert {st.sequence for st in got.values()} == {digest(["Peace", "Palm"])}
            assert got[2].vote is None and got[2].last_decision == "Palm"  # it followed
            # robot 3 starts now: it asks the others for their decisions and applies them in order
            tasks.append(asyncio.create_task(run_agent(open_bus(), keys, AgentParams.from_world(cfg, 3), clock,
                                                       eyesight=sights[3], join_timeout_s=2.0)))

            async def caught_up():
                late = (await states(ask, keys)).get(3)
                return late if late is not None and late.decided >= 2 else None

            late = await until(caught_up, 20, "robot 3 catching up", poll_s=0.02)
            assert late.sequence == digest(["Peace", "Palm"]) and late.mode.value == "stopped"
        finally:
            await stopped(*tasks)
