"""Which keys and encodings carry a robot's odometry and velocity commands.

`NativeWire`: ``hsi/robot/<id>/odom`` and ``.../cmd_vel`` with our JSON messages.
`Ros2Wire` (in `hsi.transport.ros2`): what zenoh-bridge-ros2dds exposes for a ROS 2 robot,
``tb3_<id>/odom`` (nav_msgs/Odometry) and ``tb3_<id>/cmd_vel`` (geometry_msgs/Twist or
TwistStamped), CDR-encoded. The agent and the world take a wire; nothing else changes.
"""

from __future__ import annotations

from typing import Protocol

from hsi.messages import CmdVel, Odom
from hsi.transport.base import Decoder, Encoder, decoder_for
from hsi.transport.keys import Keys


class Wire(Protocol):
    def odom_key(self, robot: int | str) -> str: ...
    def cmd_vel_key(self, robot: int | str) -> str: ...
    def robot_of(self, key: str) -> int | None: ...
    odom_decoder: Decoder
    cmd_vel_decoder: Decoder
    odom_encoder: Encoder | None
    cmd_vel_encoder: Encoder | None


class NativeWire:
    odom_encoder = None  # a message's own JSON encoding
    cmd_vel_encoder = None

    def __init__(self, keys: Keys) -> None:
        self.keys = keys

    def odom_key(self, robot: int | str) -> str:
        return self.keys.odom(robot)

    def cmd_vel_key(self, robot: int | str) -> str:
        return self.keys.cmd_vel(robot)

    def robot_of(self, key: str) -> int | None:
        return self.keys.robot_of(key)

    odom_decoder = staticmethod(decoder_for(Odom))
    cmd_vel_decoder = staticmethod(decoder_for(CmdVel))
