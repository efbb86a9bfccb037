"""The ROS 2 profile: real TurtleBot3s reached through zenoh-bridge-ros2dds.

The bridge maps a robot's ROS topics to zenoh keys without the leading slash (its
``namespace`` option, if set, prefixes them) and forwards payloads as plain CDR: little-endian,
a 4-byte encapsulation header, then the message. Per robot ``N`` (namespace ``tb3_N``):

| key (default)    | ROS type                                                           | direction       |
|------------------|--------------------------------------------------------------------|-----------------|
| ``tb3_N/cmd_vel``| ``geometry_msgs/msg/Twist`` (Humble) or ``TwistStamped`` (Jazzy+)   | agent -> robot  |
| ``tb3_N/odom``   | ``nav_msgs/msg/Odometry``, frame ``odom``, child ``base_footprint`` | robot -> agent  |
| ``tb3_N/scan``   | ``sensor_msgs/msg/LaserScan``, frame ``base_scan`` (the LDS-01)    | robot -> agent  |

Only the planar parts carry our messages: ``linear.x`` is `CmdVel.v` (m/s), ``angular.z`` is
`CmdVel.omega` (rad/s); an odometry pose is ``position.x, y`` (m) and the yaw of its orientation
quaternion, its twist ``linear.x`` and ``angular.z``. A laser scan keeps its angles and ranges
(`Scan`); readings a driver marks as no return (inf, NaN, out of its own range) become 0.0.
ROS stamps are ``sec`` + ``nanosec``.

Encoding and decoding go through the maintained ``rosbags`` library (its typestores hold the
message definitions of each distro; no ROS install needed). A payload that does not decode,
or decodes to non-finite numbers, raises `Ros2DecodeError` and nothing else, so a subscriber
can drop and count it.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from hsi.messages import SCAN_BEAMS_MAX, CmdVel, Odom, Scan

TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
LASER_SCAN = "sensor_msgs/msg/LaserScan"


class Ros2DecodeError(ValueError):
    """A payload that is not the CDR of the expected ROS message (one-line message)."""


class Ros2Profile(BaseModel):
    """How our robots appear on a ROS 2 system bridged into zenoh."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    namespace: str = Field("tb3_{id}", description="robot namespace; {id} is our robot id (0..N-1)")
    distro: Literal["humble", "jazzy"] = Field("humble", description="ROS 2 distro of the robots")
    stamped: bool | None = Field(None, description="cmd_vel as TwistStamped; None: per distro (jazzy: yes)")
    cmd_vel_topic: str = Field("cmd_vel", description="topic under the namespace")
    odom_topic: str = Field("odom", description="topic under the namespace")
    odom_frame: str = Field("odom", description="frame_id of the Odometry we publish")
    base_frame: str = Field("base_footprint", description="child_frame_id of the Odometry we publish")
    cmd_vel_frame: str = Field("", description="frame_id of a TwistStamped command")
    scan_topic: str = Field("scan", description="topic under the namespace")
    scan_frame: str = Field("base_scan", description="frame_id of the LaserScan we publish (the LDS-01's)")

    @field_validator("namespace")
    @classmethod
    def _pattern(cls, v: str) -> str:
        if v.count("{id}") != 1 or v.replace("{id}", "").count("{") or v.replace("{id}", "").count("}"):
            raise ValueError(f"namespace {v!r} must contain {{id}} exactly once and no other braces")
        if v.startswith("/") or v.endswith("/") or "//" in v or any(c in v for c in "*$?# "):
            raise ValueError(f"namespace {v!r} must be a zenoh key without wildcards or leading/trailing '/'")
        return v

    @field_validator("cmd_vel_topic", "odom_topic", "scan_topic")
    @classmethod
    def _topic(cls, v: str) -> str:
        if not v or v.startswith("/") or v.endswith("/") or any(c in v for c in "*$?# {}"):
            raise ValueError(f"topic {v!r} must be a relative zenoh key without wildcards")
        return v

    @property
    def twist_type(self) -> str:
        """The ROS type of cmd_vel under this profile."""
        stamped = self.distro != "humble" if self.stamped is None else self.stamped
        return TWIST_STAMPED if stamped else TWIST

    # -- keys ------------------------------------------------------------------------------
    def cmd_vel_key(self, robot: int | None) -> str:
        """``tb3_<robot>/cmd_vel``; ``robot=None``: the key expression matching every robot."""
        return f"{self._ns(robot)}/{self.cmd_vel_topic}"

    def odom_key(self, robot: int | None) -> str:
        """``tb3_<robot>/odom``; ``robot=None``: the key expression matching every robot."""
        return f"{self._ns(robot)}/{self.odom_topic}"

    def scan_key(self, robot: int | None) -> str:
        """``tb3_<robot>/scan``; ``robot=None``: the key expression matching every robot."""
        return f"{self._ns(robot)}/{self.scan_topic}"

    def _ns(self, robot: int | None) -> str:
        if robot is not None:
            return self.namespace.format(id=int(robot))
        # zenoh's ``*`` must be a whole chunk; ``$*`` matches part of one (``tb3_$*``).
        return "/".join("*" if c == "{id}" else c.replace("{id}", "$*") for c in self.namespace.split("/"))

    def robot_of(self, key: str) -> int | None:
        """Our robot id in a cmd_vel, odom or scan key of this profile, or None."""
        head, _, tail = self.namespace.partition("{id}")
        for topic in (self.cmd_vel_topic, self.odom_topic, self.scan_topic):
            suffix = f"{tail}/{topic}"
            if key.startswith(head) and key.endswith(suffix):
                middle = key[len(head) : len(key) - len(suffix)]
                if middle.isdigit() and middle.isascii() and len(middle) <= 6:
                    return int(middle)
        return None


@lru_cache(maxsize=4)
def typestore(distro: str):
    """The rosbags typestore of a distro (message definitions as the robots have them)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore({"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY}[distro])


# -- helpers -------------------------------------------------------------------------------
def ros_time(stamp: float) -> tuple[int, int]:
    """Seconds -> ``(sec, nanosec)`` of ``builtin_interfaces/Time`` (int32, uint32)."""
    if not math.isfinite(stamp) or not 0 <= stamp < 2**31:
        raise ValueError(f"stamp {stamp} s does not fit a ROS time (0 <= stamp < 2**31)")
    sec = math.floor(stamp)
    nanosec = round((stamp - sec) * 1e9)
    if nanosec >= 1_000_000_000:  # rounding carried into the next second
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return sec, nanosec


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``yaw`` rad about +z."""
    return 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """The heading (rad, about +z, in [-pi, pi]) of a quaternion; any non-zero scale is fine."""
    # The rotated +x axis, projected on the floor: atan2 of its components. Both components
    # scale with |q|^2, so an unnormalised quaternion gives the same yaw; dividing by the
    # largest component first keeps the squares finite for any finite quaternion.
    scale = max(abs(x), abs(y), abs(z), abs(w))
    if scale > 0 and math.isfinite(scale):
        x, y, z, w = x / scale, y / scale, z / scale, w / scale
    return math.atan2(2 * (w * z + x * y), w * w + x * x - y * y - z * z)


def _header(t, stamp: float, frame_id: str):
    sec, nanosec = ros_time(stamp)
    return t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id)


def _decode(payload: bytes, typename: str, distro: str):
    try:
        return typestore(distro).deserialize_cdr(payload, typename)
    # rosbags raises SerdeError for what it recognises; the rest guard its lower layers
    # (struct, numpy, utf-8) so that one exception type reaches the caller whatever the bytes.
    except Exception as e:  # noqa: BLE001 - rewrapped, never swallowed
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise Ros2DecodeError(f"not a CDR {typename} ({len(payload)} bytes): {reason}") from None


def _stamp(t, typename: str) -> float:
    """Seconds of a ``builtin_interfaces/Time``; a nanosecond field of a second or more is malformed."""
    if not 0 <= t.nanosec < 1_000_000_000:
        raise Ros2DecodeError(f"{typename} has a stamp with nanosec = {t.nanosec} (must be < 1e9)")
    return t.sec + t.nanosec * 1e-9


def _message(cls, typename: str, **fields):
    """``cls(**fields)``; what our message refuses (a robot id out of range...) is a decode error too."""
    from pydantic import ValidationError

    try:
        return cls(**fields)
    except ValidationError as e:
        err = e.errors()[0]
        raise Ros2DecodeError(f"{typename} does not make a valid {cls.__name__}: {'.'.join(map(str, err['loc']))}: {err['msg']}") from None


def _finite(typename: str, **values: float) -> None:
    bad = [k for k, v in values.items() if not math.isfinite(v)]
    if bad:
        raise Ros2DecodeError(f"{typename} has non-finite {', '.join(bad)}")


# -- cmd_vel -------------------------------------------------------------------------------
def encode_cmd_vel(cmd: CmdVel, stamp: float, profile: Ros2Profile = Ros2Profile()) -> bytes:
    """CDR of the profile's twist type: ``linear.x = cmd.v``, ``angular.z = cmd.omega``; a
    TwistStamped carries ``stamp`` (s, the ROS clock: `CmdVel.stamp` is our odometry stamp)."""
    t = typestore(profile.distro).types
    vec = t["geometry_msgs/msg/Vector3"]
    twist = t[TWIST](linear=vec(x=float(cmd.v), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=float(cmd.omega)))
    msg = twist if profile.twist_type == TWIST else t[TWIST_STAMPED](header=_header(t, stamp, profile.cmd_vel_frame), twist=twist)
    return bytes(typestore(profile.distro).serialize_cdr(msg, profile.twist_type))


def decode_cmd_vel(payload: bytes, robot: int, profile: Ros2Profile = Ros2Profile(), *, stamp: float = 0.0) -> CmdVel:
    """A `CmdVel` from the CDR of the profile's twist type. Its stamp is the TwistStamped's
    header stamp, or ``stamp`` for a plain Twist (which has none)."""
    msg = _decode(payload, profile.twist_type, profile.distro)
    if profile.twist_type == TWIST_STAMPED:
        stamp, twist = _stamp(msg.header.stamp, TWIST_STAMPED), msg.twist
    else:
        twist = msg
    _finite(profile.twist_type, v=twist.linear.x, omega=twist.angular.z)
    return _message(CmdVel, profile.twist_type, robot=robot, stamp=stamp, v=twist.linear.x, omega=twist.angular.z)


# -- odom ----------------------------------------------------------------------------------
def encode_odom(odom: Odom, profile: Ros2Profile = Ros2Profile()) -> bytes:
    """CDR ``nav_msgs/msg/Odometry``: header stamp ``odom.stamp``, frame ``odom``, child
    ``base_footprint``, position ``(x, y, 0)``, orientation the quaternion of ``theta``,
    twist ``linear.x = v``, ``angular.z = omega``; covariances zero (unknown)."""
    t = typestore(profile.distro).types
    qx, qy, qz, qw = yaw_to_quaternion(odom.theta)
    vec = t["geometry_msgs/msg/Vector3"]
    msg = t[ODOMETRY](
        header=_header(t, odom.stamp, profile.odom_frame),
        child_frame_id=profile.base_frame,
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=float(odom.x), y=float(odom.y), z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
            ),
            covariance=np.zeros(36, dtype=np.float64),
        ),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t[TWIST](linear=vec(x=float(odom.v), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=float(odom.omega))),
            covariance=np.zeros(36, dtype=np.float64),
        ),
    )
    return bytes(typestore(profile.distro).serialize_cdr(msg, ODOMETRY))


def decode_odom(payload: bytes, robot: int, profile: Ros2Profile = Ros2Profile()) -> Odom:
    """An `Odom` from CDR ``nav_msgs/msg/Odometry``: header stamp (s), position x, y, the yaw
    of the orientation, twist ``linear.x`` and ``angular.z``. A zero quaternion is an error."""
    msg = _decode(payload, ODOMETRY, profile.distro)
    p, q, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    _finite(ODOMETRY, x=p.x, y=p.y, qx=q.x, qy=q.y, qz=q.z, qw=q.w, v=tw.linear.x, omega=tw.angular.z)
    if q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w < 1e-12:
        raise Ros2DecodeError(f"{ODOMETRY} has a zero orientation quaternion")
    return _message(
        Odom, ODOMETRY, robot=robot, stamp=_stamp(msg.header.stamp, ODOMETRY),
        x=p.x, y=p.y, theta=quaternion_to_yaw(q.x, q.y, q.z, q.w), v=tw.linear.x, omega=tw.angular.z,
    )


# -- scan ----------------------------------------------------------------------------------
def encode_scan(scan: Scan, profile: Ros2Profile = Ros2Profile()) -> bytes:
    """CDR ``sensor_msgs/msg/LaserScan``: header stamp ``scan.stamp``, frame ``base_scan``, the
    scan's angles (``angle_max`` of its last beam) and ranges as they are (0.0: no return, as the
    LDS-01's driver sends it); ``time_increment`` and ``scan_time`` 0 (unknown), no intensities."""
    t = typestore(profile.distro).types
    ranges = np.frombuffer(scan.ranges, dtype="<f4").astype(np.float32)
    msg = t[LASER_SCAN](
        header=_header(t, scan.stamp, profile.scan_frame),
        angle_min=float(scan.angle_min),
        angle_max=float(scan.angle_min + (len(ranges) - 1) * scan.angle_increment),
        angle_increment=float(scan.angle_increment),
        time_increment=0.0,
        scan_time=0.0,
        range_min=float(scan.range_min),
        range_max=float(scan.range_max),
        ranges=ranges,
        intensities=np.zeros(0, dtype=np.float32),
    )
    return bytes(typestore(profile.distro).serialize_cdr(msg, LASER_SCAN))


def decode_scan(payload: bytes, robot: int, profile: Ros2Profile = Ros2Profile()) -> Scan:
    """A `Scan` from CDR ``sensor_msgs/msg/LaserScan``: header stamp (s), ``angle_min``,
    ``angle_increment``, ``range_min``, ``range_max`` and the ranges, every reading that is not
    a return made 0.0: inf and NaN (what drivers following REP 117 send), and anything below
    ``range_min`` or above ``range_max``. ``angle_max``, times and intensities are not kept.
    No beams, more than 4096 or a non-positive ``angle_increment`` (a clockwise scanner) are errors."""
    msg = _decode(payload, LASER_SCAN, profile.distro)
    _finite(LASER_SCAN, angle_min=msg.angle_min, angle_increment=msg.angle_increment, range_min=msg.range_min, range_max=msg.range_max)
    if not msg.angle_increment > 0:
        raise Ros2DecodeError(f"{LASER_SCAN} has angle_increment = {msg.angle_increment} rad (must be > 0: counter-clockwise beams)")
    ranges = np.asarray(msg.ranges, dtype=np.float32)
    if not 1 <= len(ranges) <= SCAN_BEAMS_MAX:
        raise Ros2DecodeError(f"{LASER_SCAN} has {len(ranges)} ranges (must be 1 to {SCAN_BEAMS_MAX})")
    with np.errstate(invalid="ignore"):  # NaN compares false: no return
        ranges = np.where((ranges >= msg.range_min) & (ranges <= msg.range_max), ranges, np.float32(0.0))
    return _message(
        Scan, LASER_SCAN, robot=robot, stamp=_stamp(msg.header.stamp, LASER_SCAN), angle_min=msg.angle_min,
        angle_increment=msg.angle_increment, range_min=msg.range_min, range_max=msg.range_max,
        ranges=ranges.astype("<f4").tobytes(),
    )


# -- the wire ------------------------------------------------------------------------------
class Ros2Wire:
    """The `hsi.transport.wire.Wire` of ROS 2 robots: the profile's keys, CDR payloads.

    Keys accept ``"*"`` for every robot (made a valid zenoh expression, ``tb3_$*/odom``). The
    decoders take the robot id from the key and raise `Ros2DecodeError` for a payload, or a
    key, that is not the profile's. The cmd_vel encoder stamps a TwistStamped with the
    command's own stamp (the stamp of the odometry it answers, which on this wire is ROS time).
    """

    def __init__(self, profile: Ros2Profile = Ros2Profile()) -> None:
        self.profile = profile

    @classmethod
    def for_distro(cls, distro: str, **fields: object) -> "Ros2Wire":
        """The default TurtleBot3 profile of ``distro`` ("humble" or "jazzy"), fields overridden."""
        from pydantic import ValidationError

        from hsi.config import ConfigError

        try:
            return cls(Ros2Profile(distro=distro, **fields))
        except ValidationError as e:
            err = e.errors()[0]
            raise ConfigError(f"ROS 2 profile: {'.'.join(map(str, err['loc']))}: {err['msg']}") from None

    def _robot(self, robot: int | str) -> int | None:
        return None if robot == "*" else int(robot)

    def odom_key(self, robot: int | str) -> str:
        return self.profile.odom_key(self._robot(robot))

    def cmd_vel_key(self, robot: int | str) -> str:
        return self.profile.cmd_vel_key(self._robot(robot))

    def scan_key(self, robot: int | str) -> str:
        return self.profile.scan_key(self._robot(robot))

    def robot_of(self, key: str) -> int | None:
        return self.profile.robot_of(key)

    def _robot_in(self, key: str) -> int:
        robot = self.profile.robot_of(key)
        if robot is None:
            raise Ros2DecodeError(f"key {key!r} names no robot of namespace {self.profile.namespace!r}")
        return robot

    def odom_decoder(self, key: str, payload: bytes) -> Odom:
        return decode_odom(payload, self._robot_in(key), self.profile)

    def cmd_vel_decoder(self, key: str, payload: bytes) -> CmdVel:
        return decode_cmd_vel(payload, self._robot_in(key), self.profile)

    def odom_encoder(self, msg: Odom) -> bytes:
        return encode_odom(msg, self.profile)

    def cmd_vel_encoder(self, msg: CmdVel) -> bytes:
        return encode_cmd_vel(msg, msg.stamp, self.profile)

    def scan_decoder(self, key: str, payload: bytes) -> Scan:
        return decode_scan(payload, self._robot_in(key), self.profile)

    def scan_encoder(self, msg: Scan) -> bytes:
        return encode_scan(msg, self.profile)


__all__ = [
    "LASER_SCAN", "ODOMETRY", "TWIST", "TWIST_STAMPED", "Ros2DecodeError", "Ros2Profile", "Ros2Wire", "decode_cmd_vel",
    "decode_odom", "decode_scan", "encode_cmd_vel", "encode_odom", "encode_scan", "quaternion_to_yaw", "ros_time",
    "typestore", "yaw_to_quaternion",
]
