"""``hsi world``: the simulator alone, the hub of a simulated testbed."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path
from typing import TYPE_CHECKING

from hsi.clock import WallClock
from hsi.config import Ros2Config, TransportConfig, WorldConfig
from hsi.nodes.common import node_bus, ros2_wire, wait_for_robots
from hsi.nodes.report import Recorder, final_states, run_report, summarise, write_outputs
from hsi.transport import Keys
from hsi.transport.wire import NativeWire
from hsi.world.loop import run_world
from hsi.world.sim import World

if TYPE_CHECKING:
    from hsi.nodes.onboard import OnboardOptions


async def world_node(
    cfg: WorldConfig, net: TransportConfig, *, seed: int = 0, ros2: Ros2Config | None = None,
    wait_for_robots_s: float = 60.0, out: Path | None = None, onboard: "OnboardOptions | None" = None,
    components: tuple = (),
) -> dict:
    """The simulator alone: robots' commands in, odometry out, until all reach the goal or the
    time limit (counted from when every robot is up). Returns the same summary as ``hsi run``.

    With ``ros2`` it plays ROS 2 TurtleBot3s (commands in and odometry out on ``tb3_N/...``,
    CDR) and the overhead tracker (odometry on our keys) at once.

    With onboard perception (``onboard``) it also simulates every robot's camera
    (`hsi.nodes.onboard.run_cameras`): the hand the operator shows (``hsi/operator/hand``), seen
    from each robot, on ``hsi/robot/<id>/camera``.

    ``components`` run beside the world on its bus from the start (the live Foxglove view), each
    a coroutine function of (bus, keys, clock), cancelled at the end."""
    clock, keys = WallClock(), Keys(net.prefix)
    wire, also_odom = (ros2_wire(ros2), NativeWire(keys)) if ros2 else (None, None)
    started = time.perf_counter()
    bus = await node_bus(net, hub=True, clock=clock, seed=seed, role="world")
    recorder = Recorder(run_report(cfg, keys))
    beside: list[asyncio.Task] = []
    try:
        bus.declare_presence(keys.alive("world"))  # up while it waits for the robots, too
        recording = asyncio.create_task(recorder.run(bus, keys), name="recorder")
        beside += [asyncio.create_task(c(bus, keys, clock), name=f"component-{j}") for j, c in enumerate(components)]
        await wait_for_robots(bus, keys, cfg.swarm.count, wait_for_robots_s)
        world = World(cfg)
        cameras = None
        if onboard is not None:
            from hsi.nodes.onboard import run_cameras, view_config

            cameras = asyncio.create_task(run_cameras(bus, keys, clock, cfg, onboard.hand(seed), view=view_config(cfg, onboard.view),
                                                      seed=seed), name="cameras")
        outcome = await run_world(world, bus, keys, clock, seed=seed, lockstep=False, wire=wire, also_odom=also_odom,
                                  report=recorder.report)
        await asyncio.sleep(0.2)  # the last states in flight
        tasks = [t for t in (recording, cameras, *beside) if t is not None]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        summary = summarise(cfg, world, outcome, recorder, [bus], started=started, final=await final_states(bus, keys)) | {
            "transport": "zenoh", "realtime": True, "seed": seed, "delay_s": net.delay_s, "loss": net.loss,
            "presence": [p | {"t": round(p["t"] - outcome.t0, 3)} for p in outcome.presence],
        }
        if (hub := getattr(bus, "hub", None)) is not None:  # the secure hub runs in this process
            summary["denied"] = hub.denials.snapshot()
        if out is not None:
            summary["out"] = str(out)
            write_outputs(out, cfg, outcome, recorder, world, summary)
        return summary
    finally:
        for task in beside:
            task.cancel()
        await asyncio.gather(*beside, return_exceptions=True)
        await bus.close()
