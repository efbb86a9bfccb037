"""``hsi robot``: one robot agent, the process for a Raspberry Pi (no torch, no camera)."""

from __future__ import annotations

from hsi.clock import WallClock
from hsi.config import AgentParams, Ros2Config, TransportConfig
from hsi.nodes.common import node_bus, ros2_wire
from hsi.security.keys import robot_role
from hsi.swarm.agent import run_agent
from hsi.swarm.plausible import Limits
from hsi.transport import Keys
from hsi.transport.wire import NativeWire, SplitWire, Wire


async def robot_node(params: AgentParams, net: TransportConfig, *, ros2: Ros2Config | None = None,
                     ros2_odom: bool = False, seed: int = 0, limits: Limits | None = None) -> None:
    """One robot agent, until cancelled. With ``ros2`` its commands go to a ROS 2 base
    (``tb3_N/cmd_vel``); it steers by the overhead tracker's odometry on our keys, or with
    ``ros2_odom`` by the robot's own ``tb3_N/odom`` (wheel odometry in its own frame).
    ``limits``: what its odometry may plausibly say (`hsi.swarm.plausible.Limits.from_world`)."""
    clock, keys = WallClock(), Keys(net.prefix)
    wire: Wire | None = None
    if ros2 is not None:
        ros = ros2_wire(ros2)
        wire = ros if ros2_odom else SplitWire(odom=NativeWire(keys), cmd_vel=ros)
    bus = await node_bus(net, hub=False, clock=clock, seed=seed, role=robot_role(params.robot))
    try:
        await run_agent(bus, keys, params, clock, wire=wire or NativeWire(keys), limits=limits)
    finally:
        await bus.close()
