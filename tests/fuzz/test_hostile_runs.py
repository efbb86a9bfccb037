"""Whole runs with a hostile component on the bus: what the issue measured, and the run still
succeeds. The component publishes beside the real traffic on the run's own clock."""

import math

import numpy as np
import pytest

from hsi.clock import Clock
from hsi.config import TransportConfig, load_world
from hsi.messages import Odom
from hsi.nodes.run import RunOptions, run
from hsi.transport import Bus, Keys
from hsi.world.sim import World


def publisher(key_payloads, rate_hz: float):
    """A component that publishes each (key, payload) of ``key_payloads(t)`` ``rate_hz`` times a second."""

    async def component(bus: Bus, keys: Keys, clock: Clock) -> None:
        t = clock.now()
        while True:
            for key, payload in key_payloads(keys, t):
                bus.put_bytes(key, payload)
            t += 1.0 / rate_hz
            await clock.sleep_until(t)

    return component


@pytest.mark.parametrize("kind", ["memory", "zenoh"])
async def test_nan_and_infinite_commands_never_reach_the_world(kind):
    """Measured before: this payload validated as a CmdVel, and twenty world steps later robot
    0's pose was (nan, nan) and the run's minimum clearance read inf."""
    nan_cmd = b'{"robot":0,"stamp":1,"v":NaN,"omega":Infinity}'
    attack = publisher(lambda keys, t: [(keys.cmd_vel(0), nan_cmd)], 20.0)
    s = await run(RunOptions(world=load_world("testbed3"), transport=TransportConfig(kind=kind), components=(attack,)))
    assert s["success"], s
    assert math.isfinite(s["min_clearance_m"]) and 0 < s["min_clearance_m"] < 1
    assert s["dropped_messages"]["invalid"] >= 20 * s["sim_time_s"] * 0.9  # the world dropped each one


def test_the_world_zeroes_a_non_finite_command_and_counts_it():
    world = World(load_world("testbed3"))
    world.reset(seed=0)
    commands = np.array([[math.nan, math.inf], [0.1, 0.0], [0.1, -math.inf]])
    for _ in range(20):
        world.step(commands)
    poses = world.poses()
    assert np.isfinite(poses).all() and math.isfinite(world.metrics.min_clearance)
    assert world.metrics.non_finite == 40 and poses[1, 0] > poses[0, 0]  # robot 1 moved, 0 and 2 stood


@pytest.mark.parametrize("kind", ["memory", "zenoh"])
async def test_absurd_odometry_beside_the_real_one_is_refused_and_the_run_succeeds(kind):
    """Measured before, over zenoh: x = 1e308, stamp = 1e308 on robot 0's key 20 times a
    second made testbed3 fail with two wall collisions, and robot 2 missed the goal too (the
    operator's progress trigger took the pose at its word)."""
    absurd = Odom(robot=0, stamp=1e308, x=1e308, y=1e308, theta=0.0).encode()
    attack = publisher(lambda keys, t: [(keys.odom(0), absurd)], 20.0)
    s = await run(RunOptions(world=load_world("testbed3"), transport=TransportConfig(kind=kind), components=(attack,)))
    assert s["success"], s
    assert s["reached"] == [True, True, True] and s["collisions"] == 0
    assert s["refused_odometry"]["0"] > 0 and s["refused_odometry"].get("1", 0) == 0  # said in robot 0's state
    assert s["refused_odometry_by_operator"]["0"] > 0


async def test_a_tracker_that_swaps_two_markers_now_and_then_does_not_break_the_run():
    """Every 3 s, for one frame, robot 0's odometry claims robot 2's lane (1.2 m to the side: a
    tracker confusing two markers): plausible numbers, impossible motion. (A second source that
    publishes a consistent track of its own from the start is another matter: the gate believes
    the first track it sees; `hsi.swarm.plausible` says so.)"""
    world = load_world("testbed3")

    def swapped(keys, t):
        return [(keys.odom(0), Odom(robot=0, stamp=t, x=0.5 + 0.1 * t, y=1.85, theta=0.0).encode())] if t >= 1.0 else []

    s = await run(RunOptions(world=world, transport=TransportConfig(kind="memory"), components=(publisher(swapped, 1 / 3),)))
    assert s["success"], s
    assert s["refused_odometry"]["0"] >= int(s["sim_time_s"] // 3) - 1 and s["late_ticks"] == 0


async def test_negative_control_without_the_gate_the_absurd_odometry_breaks_the_run(monkeypatch):
    """The attack above, with every plausibility gate believing everything: the issue's failure."""
    from hsi.swarm import plausible

    # every gate is a `GateRows`: the agents' (their decision core's) and the operator's; each believes every pose
    monkeypatch.setattr(plausible.GateRows, "admit", lambda self, fresh, x, y, stamp, now: fresh)
    absurd = Odom(robot=0, stamp=1e308, x=1e308, y=1e308, theta=0.0).encode()
    attack = publisher(lambda keys, t: [(keys.odom(0), absurd)], 20.0)
    s = await run(RunOptions(world=load_world("testbed3"), transport=TransportConfig(kind="memory"), components=(attack,)))
    assert not s["success"] and s["collisions_by_kind"]["robot_wall"] >= 1 and not all(s["reached"])
