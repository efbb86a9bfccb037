"""A robot agent on a ROS 2 TurtleBot3's wire: what it publishes, decoded by rosbags itself."""

import asyncio

import numpy as np

from rosbags.typesys import Stores, get_typestore

from hsi.clock import WallClock
from hsi.config import AgentParams, load_world
from hsi.messages import GestureEvent, Odom, RobotState, Scan
from hsi.swarm.agent import run_agent
from hsi.transport import Keys, MemoryHub
from hsi.transport.ros2 import Ros2Wire, encode_scan
from hsi.transport.wire import NativeWire, SplitWire
from tests.waiting import stopped, until


async def test_commands_go_to_the_bridge_keys_as_cdr_twists():
    """With its safety filter (the default) the agent reads the robot's own LDS-01 on
    ``tb3_2/scan`` (sensor_msgs/LaserScan, CDR); without a scan it would not move."""
    hub, keys = MemoryHub(), Keys()
    wire = SplitWire(odom=NativeWire(keys), cmd_vel=Ros2Wire.for_distro("humble"))
    params = AgentParams.from_world(load_world("testbed3"), 2)
    raw = []
    hub.add("tb3_2/cmd_vel", lambda key, payload: raw.append((key, payload)))
    world = hub.bus()
    states = world.subscribe({keys.state(2): RobotState})
    task = asyncio.create_task(run_agent(hub.bus(), keys, params, WallClock(), wire=wire), name="agent-2")
    try:
        await until(states.pending, 5, "the agent's first state (it has subscribed and read the log)")
        world.put(keys.gesture, GestureEvent(gesture="Peace", stamp=0.0, seq=0))
        nothing_near = np.zeros(360, dtype="<f4")  # (no return on any beam)
        scan = Scan(robot=2, stamp=WallClock().now(), ranges=nothing_near.tobytes())
        world.put_bytes("tb3_2/scan", encode_scan(scan))
        # heading a bit left of the path; stamped now (the agent refuses odometry from long ago)
        world.put(keys.odom(2), Odom(robot=2, stamp=WallClock().now(), x=0.5, y=1.85, theta=0.3))
        await until(lambda: raw, 2.0, "the agent's Twist on tb3_2/cmd_vel", poll_s=0.01)
    finally:
        await stopped(task)
    key, payload = raw[0]
    twist = get_typestore(Stores.ROS2_HUMBLE).deserialize_cdr(payload, "geometry_msgs/msg/Twist")
    assert key == "tb3_2/cmd_vel"
    assert 0 < twist.linear.x <= 0.15
    assert twist.angular.z < 0  # turns right, back towards y = 1.85
    assert twist.linear.y == twist.linear.z == twist.angular.x == twist.angular.y == 0.0
