"""The ROS 2 profile: CDR through rosbags, checked against the wire layout and rosbags' own decoder."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
import zenoh
from pydantic import ValidationError
from rosbags.typesys import Stores, get_typestore

from hsi.messages import CmdVel, Odom
from hsi.transport.ros2 import (
    ODOMETRY,
    TWIST,
    TWIST_STAMPED,
    Ros2DecodeError,
    Ros2Profile,
    Ros2Wire,
    decode_cmd_vel,
    decode_odom,
    encode_cmd_vel,
    encode_odom,
    ros_time,
)

HUMBLE = get_typestore(Stores.ROS2_HUMBLE)
JAZZY = get_typestore(Stores.ROS2_JAZZY)
CDR_LE = b"\x00\x01\x00\x00"  # encapsulation: plain CDR, little-endian, no options


def cdr_string(s: str) -> bytes:
    """A CDR string as the spec lays it out: uint32 length including the NUL, bytes, NUL."""
    data = s.encode() + b"\x00"
    return struct.pack("<I", len(data)) + data


def pad8(body: bytes) -> bytes:
    """Align to 8 bytes for a float64 (offsets count from after the encapsulation header)."""
    return body + b"\x00" * (-len(body) % 8)


# -- cmd_vel -------------------------------------------------------------------------------------
def test_twist_bytes_are_plain_little_endian_cdr():
    payload = encode_cmd_vel(CmdVel(robot=0, stamp=3.0, v=0.125, omega=-1.5), 99.0, Ros2Profile(distro="humble"))
    # geometry_msgs/Twist = two Vector3 = six float64, no padding after the 4-byte header.
    assert payload == CDR_LE + struct.pack("<6d", 0.125, 0, 0, 0, 0, -1.5)


def test_twist_decodes_with_rosbags():
    payload = encode_cmd_vel(CmdVel(robot=2, stamp=0.0, v=0.2, omega=0.7), 0.0, Ros2Profile())
    msg = HUMBLE.deserialize_cdr(payload, TWIST)
    assert (msg.linear.x, msg.linear.y, msg.linear.z) == (0.2, 0.0, 0.0)
    assert (msg.angular.x, msg.angular.y, msg.angular.z) == (0.0, 0.0, 0.7)


def test_twist_stamped_on_jazzy_carries_the_ros_stamp():
    profile = Ros2Profile(distro="jazzy")
    assert profile.twist_type == TWIST_STAMPED
    payload = encode_cmd_vel(CmdVel(robot=0, stamp=1.0, v=-0.05, omega=2.0), 1700000000.25, profile)
    msg = JAZZY.deserialize_cdr(payload, TWIST_STAMPED)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1700000000, 250_000_000)
    assert msg.header.frame_id == ""
    assert (msg.twist.linear.x, msg.twist.angular.z) == (-0.05, 2.0)
    header = struct.pack("<iI", 1700000000, 250_000_000) + cdr_string("")
    assert payload == CDR_LE + pad8(header) + struct.pack("<6d", -0.05, 0, 0, 0, 0, 2.0)


def test_stamped_is_selectable_independently_of_the_distro():
    assert Ros2Profile(distro="humble", stamped=True).twist_type == TWIST_STAMPED
    assert Ros2Profile(distro="jazzy", stamped=False).twist_type == TWIST
    assert Ros2Profile(distro="humble").twist_type == TWIST


def test_decode_cmd_vel_of_bytes_laid_out_by_hand():
    twist = CDR_LE + struct.pack("<6d", 0.1, 0.0, 0.0, 0.0, 0.0, -0.3)
    cmd = decode_cmd_vel(twist, 4, Ros2Profile(), stamp=7.5)
    assert (cmd.robot, cmd.stamp, cmd.v, cmd.omega) == (4, 7.5, 0.1, -0.3)
    stamped = CDR_LE + pad8(struct.pack("<iI", 12, 500_000_000) + cdr_string("base_link")) + struct.pack(
        "<6d", 0.22, 0, 0, 0, 0, 1.0)
    cmd = decode_cmd_vel(stamped, 1, Ros2Profile(distro="jazzy"))
    assert (cmd.stamp, cmd.v, cmd.omega) == (12.5, 0.22, 1.0)


# -- odom ----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "yaw, quaternion",
    [
        (0.0, (0.0, 0.0, 0.0, 1.0)),
        (math.pi / 2, (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))),
        (math.pi / 3, (0.0, 0.0, 0.5, math.sqrt(3) / 2)),  # half-angle 30 deg
        (-3 * math.pi / 4, (0.0, 0.0, -math.sin(3 * math.pi / 8), math.cos(3 * math.pi / 8))),
    ],
)
def test_odometry_decodes_with_rosbags(yaw, quaternion):
    odom = Odom(robot=1, stamp=42.000001, x=1.25, y=-0.5, theta=yaw, v=0.15, omega=-0.4)
    msg = HUMBLE.deserialize_cdr(encode_odom(odom), ODOMETRY)
    assert msg.header.frame_id == "odom" and msg.child_frame_id == "base_footprint"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (42, 1000)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    assert (p.x, p.y, p.z) == (1.25, -0.5, 0.0)
    assert (q.x, q.y, q.z, q.w) == pytest.approx(quaternion, abs=1e-12)
    assert (msg.twist.twist.linear.x, msg.twist.twist.angular.z) == (0.15, -0.4)
    assert msg.pose.covariance.shape == (36,) and not msg.pose.covariance.any()


def robot_odometry(yaw_quaternion, x=0.3, y=0.4, sec=5, nanosec=0, v=0.1, omega=0.0) -> bytes:
    """What a TurtleBot3 would send, built with rosbags' own types (not with our encoder)."""
    t = HUMBLE.types
    vec = t["geometry_msgs/msg/Vector3"]
    msg = t[ODOMETRY](
        header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="odom"),
        child_frame_id="base_footprint",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](**dict(zip("xyzw", yaw_quaternion))),
            ),
            covariance=np.eye(6).ravel(),
        ),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t[TWIST](linear=vec(x=v, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=omega)),
            covariance=np.zeros(36),
        ),
    )
    return bytes(HUMBLE.serialize_cdr(msg, ODOMETRY))


def test_decode_odom_of_a_robot_message():
    half = math.radians(100) / 2
    odom = decode_odom(robot_odometry((0, 0, math.sin(half), math.cos(half)), sec=9, nanosec=5_000_000, omega=0.3), 2)
    assert odom.robot == 2 and odom.stamp == pytest.approx(9.005)
    assert (odom.x, odom.y, odom.v, odom.omega) == (0.3, 0.4, 0.1, 0.3)
    assert odom.theta == pytest.approx(math.radians(100), abs=1e-12)


def test_decode_odom_accepts_an_unnormalised_quaternion():
    half = math.radians(-170) / 2
    odom = decode_odom(robot_odometry((0, 0, 2 * math.sin(half), 2 * math.cos(half))), 0)
    assert odom.theta == pytest.approx(math.radians(-170), abs=1e-12)


@pytest.mark.parametrize("yaw", [-math.pi + 1e-9, -2.0, -1e-3, 0.0, 0.5, 3.0, math.pi - 1e-9])
def test_odom_round_trip(yaw):
    odom = Odom(robot=0, stamp=1.5, x=-2.0, y=3.0, theta=yaw, v=-0.1, omega=2.5)
    back = decode_odom(encode_odom(odom), 0)
    assert back.model_dump(exclude={"theta"}) == odom.model_dump(exclude={"theta"})
    assert math.remainder(back.theta - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


# -- what must not decode ------------------------------------------------------------------------
def malformed() -> list[tuple[str, bytes]]:
    odom = encode_odom(Odom(robot=0, stamp=1.0, x=0.0, y=0.0, theta=0.0))
    rng = np.random.default_rng(7)
    return [
        ("empty", b""),
        ("header only", CDR_LE),
        ("truncated", odom[:100]),
        ("too long", odom + b"\x00" * 8),
        ("unknown encapsulation", b"\x07\x07\x00\x00" + odom[4:]),
        ("a twist", CDR_LE + struct.pack("<6d", 0, 0, 0, 0, 0, 0)),
        ("json", b'{"robot": 0, "x": 1.0}'),
        *[(f"random {i}", CDR_LE + rng.bytes(int(rng.integers(0, 800)))) for i in range(20)],
    ]


@pytest.mark.parametrize("name, payload", malformed(), ids=[n for n, _ in malformed()])
def test_malformed_odometry_raises_the_decode_error(name, payload):
    with pytest.raises(Ros2DecodeError) as err:
        decode_odom(payload, 0)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("profile", [Ros2Profile(distro="humble"), Ros2Profile(distro="jazzy")])
def test_malformed_cmd_vel_raises_the_decode_error(profile):
    odom = encode_odom(Odom(robot=0, stamp=1.0, x=0.0, y=0.0, theta=0.0))
    for payload in (b"", CDR_LE + b"\x00" * 10, odom, b"\xff" * 60):
        with pytest.raises(Ros2DecodeError):
            decode_cmd_vel(payload, 0, profile)


def test_non_finite_values_and_a_zero_quaternion_are_rejected():
    with pytest.raises(Ros2DecodeError, match="non-finite"):
        decode_cmd_vel(CDR_LE + struct.pack("<6d", math.nan, 0, 0, 0, 0, 0), 0)
    with pytest.raises(Ros2DecodeError, match="non-finite"):
        decode_odom(robot_odometry((0, 0, 0, 1), x=math.inf), 0)
    with pytest.raises(Ros2DecodeError, match="zero"):
        decode_odom(robot_odometry((0, 0, 0, 0)), 0)


# -- keys and stamps -----------------------------------------------------------------------------
def test_keys_follow_the_bridge_mapping():
    p = Ros2Profile()
    assert (p.cmd_vel_key(0), p.odom_key(12)) == ("tb3_0/cmd_vel", "tb3_12/odom")
    assert (p.robot_of("tb3_12/odom"), p.robot_of("tb3_3/cmd_vel")) == (12, 3)
    assert p.robot_of("tb3_x/odom") is None and p.robot_of("hsi/robot/1/odom") is None
    lab = Ros2Profile(namespace="lab/bot{id}", odom_topic="odom_raw")
    assert lab.odom_key(5) == "lab/bot5/odom_raw" and lab.robot_of("lab/bot5/odom_raw") == 5


def test_wildcards_are_valid_zenoh_key_expressions():
    for p in (Ros2Profile(), Ros2Profile(namespace="{id}"), Ros2Profile(namespace="lab/tb3_{id}")):
        every = zenoh.KeyExpr(p.odom_key(None))
        assert every.intersects(zenoh.KeyExpr(p.odom_key(7)))
        assert not every.intersects(zenoh.KeyExpr(p.cmd_vel_key(7)))


@pytest.mark.parametrize("namespace", ["tb3", "tb3_{id}_{id}", "/tb3_{id}", "tb3_{id}/", "tb3_{name}{id}", "a*/{id}"])
def test_bad_namespace_is_rejected(namespace):
    with pytest.raises(ValidationError):
        Ros2Profile(namespace=namespace)


def test_ros_time():
    assert ros_time(0.0) == (0, 0)
    assert ros_time(5.000000001) == (5, 1)
    assert ros_time(1.9999999999) == (2, 0)  # rounds up into the next second
    for bad in (-0.5, math.nan, 2.0**31):
        with pytest.raises(ValueError):
            ros_time(bad)


# -- the wire the agent and the world use ----------------------------------------------------------
def test_ros2_wire_on_a_bus_speaks_cdr():
    from hsi.transport import MemoryBus

    wire = Ros2Wire.for_distro("jazzy")
    bus = MemoryBus()
    raw = []
    bus.hub.add(wire.cmd_vel_key("*"), lambda key, payload: raw.append((key, payload)))
    inbox = bus.subscribe({wire.cmd_vel_key("*"): wire.cmd_vel_decoder, wire.odom_key("*"): wire.odom_decoder})
    bus.put(wire.cmd_vel_key(2), CmdVel(robot=2, stamp=1700000000.5, v=0.1, omega=-0.2), wire.cmd_vel_encoder)
    bus.put(wire.odom_key(1), Odom(robot=1, stamp=3.0, x=0.5, y=0.25, theta=1.0), wire.odom_encoder)
    bus.put_bytes(wire.odom_key(0), b"\x00\x01\x00\x00garbage")  # dropped and counted
    assert raw[0][0] == "tb3_2/cmd_vel"
    msg = JAZZY.deserialize_cdr(raw[0][1], TWIST_STAMPED)  # what a Jazzy TurtleBot3 would read
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.twist.linear.x, msg.twist.angular.z) == (
        1700000000, 500_000_000, 0.1, -0.2)
    key, cmd = inbox.get_nowait()
    assert (key, cmd.robot, cmd.stamp, cmd.v, cmd.omega) == ("tb3_2/cmd_vel", 2, 1700000000.5, 0.1, -0.2)
    key, odom = inbox.get_nowait()
    assert (key, odom.robot, odom.x, odom.y) == ("tb3_1/odom", 1, 0.5, 0.25)
    assert odom.theta == pytest.approx(1.0, abs=1e-12)
    assert inbox.get_nowait() is None and bus.stats.invalid["tb3_0/odom"] == 1


def test_ros2_wire_keys_and_errors():
    from hsi.config import ConfigError

    wire = Ros2Wire.for_distro("humble")
    assert (wire.odom_key(3), wire.cmd_vel_key("*"), wire.robot_of("tb3_3/odom")) == ("tb3_3/odom", "tb3_$*/cmd_vel", 3)
    with pytest.raises(Ros2DecodeError, match="names no robot"):
        wire.odom_decoder("hsi/robot/0/odom", encode_odom(Odom(robot=0, stamp=0.0, x=0.0, y=0.0, theta=0.0)))
    with pytest.raises(ConfigError, match="distro"):
        Ros2Wire.for_distro("iron")
