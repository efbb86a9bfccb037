"""Which keys and encodings carry a robot's odometry, velocity commands and laser scans.

`NativeWire`: ``hsi/robot/<id>/odom``, ``.../cmd_vel`` and ``.../scan`` with our JSON messages.
`Ros2Wire` (in `hsi.transport.ros2`): what zenoh-bridge-ros2dds exposes for a ROS 2 robot,
``tb3_<id>/odom`` (nav_msgs/Odometry), ``tb3_<id>/cmd_vel`` (geometry_msgs/Twist or
TwistStamped) and ``tb3_<id>/scan`` (sensor_msgs/LaserScan), CDR-encoded. The agent and the
world take a wire; nothing else changes.
"""

from __future__ import annotations

from typing import Protocol

from hsi.messages import CmdVel, Odom, Scan
from hsi.transport.base import Decoder, Encoder, decoder_for
from hsi.transport.keys import Keys


class Wire(Protocol):
    def odom_key(self, robot: int | str) -> str: ...
    def cmd_vel_key(self, robot: int | str) -> str: ...
    def scan_key(self, robot: int | str) -> str: ...
    def robot_of(self, key: str) -> int | None: ...
    odom_decoder: Decoder
    cmd_vel_decoder: Decoder
    scan_decoder: Decoder
    odom_encoder: Encoder | None
    cmd_vel_encoder: Encoder | None
    scan_encoder: Encoder | None


class NativeWire:
    odom_encoder = None  # a message's own JSON encoding
    cmd_vel_encoder = None
    scan_encoder = None

    def __init__(self, keys: Keys) -> None:
        self.keys = keys

    def odom_key(self, robot: int | str) -> str:
        return self.keys.odom(robot)

    def cmd_vel_key(self, robot: int | str) -> str:
        return self.keys.cmd_vel(robot)

    def scan_key(self, robot: int | str) -> str:
        return self.keys.scan(robot)

    def robot_of(self, key: str) -> int | None:
        return self.keys.robot_of(key)

    odom_decoder = staticmethod(decoder_for(Odom))
    cmd_vel_decoder = staticmethod(decoder_for(CmdVel))
    scan_decoder = staticmethod(decoder_for(Scan))


class SplitWire:
    """Odometry from one wire, commands on another: a real TurtleBot3 steered by the overhead
    tracker's odometry (ours, in arena coordinates) while its base takes ROS 2 ``cmd_vel``. A
    robot's own ``odom`` is wheel odometry in its own frame, zeroed at boot: not the arena's.
    Scans come from the robot's side, the ``cmd_vel`` wire: a scan is the robot's own sensor,
    ranges in its body frame, which needs no arena coordinates (the tracker has no scanner)."""

    def __init__(self, odom: Wire, cmd_vel: Wire) -> None:
        self.odom, self.cmd = odom, cmd_vel
        self.odom_key, self.odom_decoder, self.odom_encoder = odom.odom_key, odom.odom_decoder, odom.odom_encoder
        self.cmd_vel_key, self.cmd_vel_decoder, self.cmd_vel_encoder = cmd_vel.cmd_vel_key, cmd_vel.cmd_vel_decoder, cmd_vel.cmd_vel_encoder
        self.scan_key, self.scan_decoder, self.scan_encoder = cmd_vel.scan_key, cmd_vel.scan_decoder, cmd_vel.scan_encoder

    def robot_of(self, key: str) -> int | None:
        return self.cmd.robot_of(key) if self.cmd.robot_of(key) is not None else self.odom.robot_of(key)
