"""Hostile payloads through a real bus, both transports: on every key at once, each bad message
is dropped and counted exactly once, and the valid messages sent after them still arrive (the
subscriber neither crashed nor stalled)."""

import asyncio

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsi.config import TransportConfig
from hsi.messages import CmdVel, GestureEvent, Odom, RobotState
from hsi.transport import local_network
from hsi.transport.ros2 import Ros2Wire
from tests.fuzz.payloads import SPECS, bad, cut_or_flip, keys_for, ros_odometry, ros_twist
from tests.fuzz.budget import FUZZ
from tests.waiting import reached

ROS = Ros2Wire()
TOPICS = {  # key -> (decoder spec, a valid sentinel payload)
    keys_for("odom"): (Odom, Odom(robot=0, stamp=1, x=1, y=1, theta=0).encode()),
    keys_for("cmd_vel"): (CmdVel, CmdVel(robot=0, stamp=1, v=0.1, omega=0).encode()),
    keys_for("gesture"): (GestureEvent, GestureEvent(gesture="Palm", stamp=1, seq=0).encode()),
    keys_for("state"): (RobotState, RobotState(robot=0, stamp=1, mode="stopped", cohesion_step=0, spacing=0.6, waypoint=0, x=0, y=0).encode()),
    ROS.odom_key(0): (ROS.odom_decoder, ros_odometry(ROS.profile, stamp=(1, 0), position=(1.0, 1.0))),
    ROS.cmd_vel_key(0): (ROS.cmd_vel_decoder, ros_twist(ROS.profile, v=0.1)),
}
JSON = {keys_for(n): n for n in SPECS}


def hostile_on(key: str) -> st.SearchStrategy[bytes]:
    if key in JSON:
        return bad(SPECS[JSON[key]])
    valid = st.just(TOPICS[key][1])
    # CDR: junk bytes of a length no ROS message has, or a valid payload cut short
    return st.one_of(st.binary(max_size=20), cut_or_flip(valid).filter(lambda b: len(b) < len(TOPICS[key][1])))


batch = st.lists(st.sampled_from(sorted(TOPICS)).flatmap(lambda k: hostile_on(k).map(lambda b: (k, b))), min_size=1, max_size=40)


async def scenario(kind: str, hostile: list[tuple[str, bytes]]) -> None:
    async with local_network(TransportConfig(kind=kind)) as open_bus:
        attacker, victim = open_bus(), open_bus()
        inbox = victim.subscribe({key: spec for key, (spec, _) in TOPICS.items()}, maxsize=4096)
        await reached(attacker, victim, key="fuzz/probe")  # (a loaded machine outruns any fixed sleep)
        # zenoh drops what a full transmission queue cannot take (its congestion control for
        # data): paced, a burst of 40 payloads of up to a few hundred KiB is not a congestion test
        pace = 0.005 if kind == "zenoh" else 0
        for key, payload in hostile:
            attacker.put_bytes(key, payload)
            await asyncio.sleep(pace)
        for key, (_, sentinel) in TOPICS.items():
            attacker.put_bytes(key, sentinel)
            await asyncio.sleep(pace)
        got = []
        async with asyncio.timeout(10):
            while len(got) < len(TOPICS):
                got.append(await inbox.get())
        assert sorted(k for k, _ in got) == sorted(TOPICS)  # every sentinel, and nothing bad got through
        invalid = {k: n for k, n in victim.stats.invalid.items() if n}
        expected = {}
        for key, _ in hostile:
            expected[key] = expected.get(key, 0) + 1
        assert invalid == expected and inbox.pending() == 0
        if kind == "memory":
            assert attacker.stats.published == len(hostile) + len(TOPICS) + 1  # (and the one probe)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["memory", "zenoh"])
def test_hostile_batches_on_every_key_are_dropped_and_counted(kind):
    budget = FUZZ.max_examples if kind == "memory" else max(5, FUZZ.max_examples // 10)

    @settings(FUZZ, max_examples=budget)
    @given(batch)
    def check(hostile):
        asyncio.run(scenario(kind, hostile))

    check()
