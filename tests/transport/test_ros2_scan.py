"""Laser scans on the ROS 2 wire: CDR sensor_msgs/LaserScan through rosbags, checked against the
wire layout and rosbags' own decoder; what a real driver sends mapped to our 0.0 = no return."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from hsi.messages import CmdVel, Scan
from hsi.transport.keys import Keys
from hsi.transport.ros2 import LASER_SCAN, Ros2DecodeError, Ros2Profile, Ros2Wire, decode_scan, encode_cmd_vel, encode_scan
from hsi.transport.wire import NativeWire, SplitWire

HUMBLE = get_typestore(Stores.ROS2_HUMBLE)
CDR_LE = b"\x00\x01\x00\x00"  # encapsulation: plain CDR, little-endian, no options
LDS = dict(angle_min=0.0, angle_increment=2 * math.pi / 360, range_min=0.12, range_max=3.5)


def cdr_string(s: str) -> bytes:
    """A CDR string as the spec lays it out: uint32 length including the NUL, bytes, NUL."""
    data = s.encode() + b"\x00"
    return struct.pack("<I", len(data)) + data


def pad4(body: bytes) -> bytes:
    """Align to 4 bytes for a float32 or a uint32 (offsets count from after the encapsulation header)."""
    return body + b"\x00" * (-len(body) % 4)


def f32(values) -> bytes:
    return np.asarray(values, dtype="<f4").tobytes()


def lds_scan(robot: int = 3, stamp: float = 1700000000.25, seed: int = 0) -> Scan:
    """A 360-beam scan as our simulated LDS-01 makes one: returns from 0.12 to 3.5 m, a third no return."""
    rng = np.random.default_rng(seed)
    ranges = np.where(rng.random(360) < 1 / 3, 0.0, rng.uniform(0.12, 3.5, 360))
    return Scan(robot=robot, stamp=stamp, ranges=f32(ranges), **LDS)


def driver_scan(ranges, *, angle_increment=2 * math.pi / 360, range_min=0.12, range_max=3.5, sec=5, nanosec=0) -> bytes:
    """What a TurtleBot3's LDS-01 driver would send, built with rosbags' own types (not with our encoder)."""
    t = HUMBLE.types
    ranges = np.asarray(ranges, dtype=np.float32)
    msg = t[LASER_SCAN](
        header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="base_scan"),
        angle_min=0.0, angle_max=angle_increment * (len(ranges) - 1), angle_increment=angle_increment,
        time_increment=0.2 / 360, scan_time=0.2, range_min=range_min, range_max=range_max,
        ranges=ranges, intensities=np.full(len(ranges), 1000.0, dtype=np.float32),
    )
    return bytes(HUMBLE.serialize_cdr(msg, LASER_SCAN))


# -- encoding --------------------------------------------------------------------------------------
def test_laser_scan_bytes_are_plain_little_endian_cdr():
    scan = Scan(robot=0, stamp=5.5, angle_min=-0.5, angle_increment=0.25, ranges=f32([0.0, 1.0, 2.5]))
    header = struct.pack("<iI", 5, 500_000_000) + cdr_string("base_scan")
    # angle_min, angle_max (the last beam's), angle_increment, time_increment, scan_time, range_min, range_max
    fields = struct.pack("<7f", -0.5, 0.0, 0.25, 0.0, 0.0, 0.12, 3.5)
    ranges = struct.pack("<I3f", 3, 0.0, 1.0, 2.5) + struct.pack("<I", 0)  # no intensities
    assert encode_scan(scan) == CDR_LE + pad4(header) + fields + ranges


def test_laser_scan_decodes_with_rosbags():
    scan = lds_scan()
    msg = HUMBLE.deserialize_cdr(encode_scan(scan), LASER_SCAN)
    assert msg.header.frame_id == "base_scan"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1700000000, 250_000_000)
    assert msg.angle_min == 0.0 and msg.angle_max == pytest.approx(2 * math.pi * 359 / 360, rel=1e-6)
    assert msg.angle_increment == pytest.approx(2 * math.pi / 360, rel=1e-7)
    assert (msg.range_min, msg.range_max) == pytest.approx((0.12, 3.5), rel=1e-7)
    assert np.array_equal(msg.ranges, scan.array) and len(msg.intensities) == 0


@pytest.mark.parametrize("distro", ["humble", "jazzy"])
def test_scan_round_trip(distro):
    profile = Ros2Profile(distro=distro)
    scan = lds_scan(robot=7, stamp=42.000001)
    back = decode_scan(encode_scan(scan, profile), 7, profile)
    assert back.ranges == scan.ranges  # float32 both ways: bit for bit
    assert (back.robot, back.stamp) == (7, pytest.approx(42.000001, abs=1e-9))
    for name in ("angle_min", "angle_increment", "range_min", "range_max"):  # float32 on the wire
        assert getattr(back, name) == pytest.approx(getattr(scan, name), rel=1e-7, abs=1e-12)


# -- decoding what a driver sends --------------------------------------------------------------------
def test_what_is_no_return_for_a_driver_reads_zero():
    readings = [math.inf, math.nan, -math.inf, -1.0, 0.05, 0.12, 1.0, 3.5, 3.6, 0.0, 100.0, 0.119]
    scan = decode_scan(driver_scan(readings, sec=12, nanosec=500_000_000), 2)
    expected = np.array([0, 0, 0, 0, 0, 0.12, 1.0, 3.5, 0, 0, 0, 0], dtype=np.float32)
    assert np.array_equal(scan.array, expected)
    assert (scan.robot, scan.stamp) == (2, 12.5)
    assert scan.range_min == pytest.approx(0.12) and scan.range_max == pytest.approx(3.5)


def test_a_driver_scan_is_kept_beam_for_beam():
    ranges = np.linspace(0.2, 3.4, 360, dtype=np.float32)
    scan = decode_scan(driver_scan(ranges), 0)
    assert np.array_equal(scan.array, ranges) and scan.angle_min == 0.0


@pytest.mark.parametrize("name, payload", [
    ("empty", b""),
    ("header only", CDR_LE),
    ("garbage", CDR_LE + b"\xff" * 40),
    ("truncated", driver_scan([1.0] * 360)[:-100]),
    ("a twist", encode_cmd_vel(CmdVel(robot=0, stamp=0.0, v=0.1, omega=0.2), 0.0)),  # valid CDR, another type
])
def test_a_malformed_payload_raises_the_decode_error(name, payload):
    with pytest.raises(Ros2DecodeError) as err:
        decode_scan(payload, 0)
    assert "\n" not in str(err.value)


def test_any_damaged_payload_is_a_valid_scan_or_the_decode_error():
    """A driver scan with 1 to 8 bytes overwritten, 400 times (seeded): a Scan whose ranges are
    all finite and within its limits (or 0.0), or Ros2DecodeError, never another exception."""
    good = driver_scan(np.linspace(0.0, 4.0, 360))
    rng = np.random.default_rng(0)
    outcomes = set()
    for _ in range(400):
        payload = np.frombuffer(good, dtype=np.uint8).copy()
        at = rng.integers(0, len(payload), rng.integers(1, 9))
        payload[at] = rng.integers(0, 256, len(at))
        try:
            scan = decode_scan(payload.tobytes(), 0)
        except Ros2DecodeError as e:
            assert "\n" not in str(e)
            outcomes.add("refused")
            continue
        a = scan.array
        assert np.isfinite(a).all() and ((a == 0) | ((a >= np.float32(scan.range_min)) & (a <= np.float32(scan.range_max)))).all()
        outcomes.add("scan")
    assert outcomes == {"scan", "refused"}


@pytest.mark.parametrize("beams, ok", [(0, False), (1, True), (4096, True), (4097, False)])
def test_beam_counts_beyond_what_a_scan_holds_are_rejected(beams, ok):
    payload = driver_scan(np.ones(beams), angle_increment=0.01)
    if ok:
        assert len(decode_scan(payload, 0).array) == beams
    else:
        with pytest.raises(Ros2DecodeError, match=f"has {beams} ranges"):
            decode_scan(payload, 0)


@pytest.mark.parametrize("increment", [0.0, -2 * math.pi / 360])
def test_a_clockwise_or_zero_angle_increment_is_rejected(increment):
    with pytest.raises(Ros2DecodeError, match="angle_increment"):
        decode_scan(driver_scan([1.0] * 360, angle_increment=increment), 0)


def test_non_finite_limits_and_a_bad_stamp_are_rejected():
    with pytest.raises(Ros2DecodeError, match="non-finite range_max"):
        decode_scan(driver_scan([1.0] * 360, range_max=math.inf), 0)
    with pytest.raises(Ros2DecodeError, match="nanosec"):
        decode_scan(driver_scan([1.0] * 360, nanosec=1_000_000_000), 0)
    with pytest.raises(Ros2DecodeError, match="range_min"):  # our Scan refuses it: a decode error too
        decode_scan(driver_scan([1.0] * 360, range_min=-0.5), 0)


# -- keys and wires ----------------------------------------------------------------------------------
def test_scan_keys_follow_the_bridge_mapping():
    p = Ros2Profile()
    assert (p.scan_key(3), p.scan_key(None)) == ("tb3_3/scan", "tb3_$*/scan")
    assert p.robot_of("tb3_12/scan") == 12 and p.robot_of("tb3_12/scan_raw") is None
    lab = Ros2Profile(namespace="lab/bot{id}", scan_topic="scan_filtered")
    assert lab.scan_key(5) == "lab/bot5/scan_filtered" and lab.robot_of("lab/bot5/scan_filtered") == 5
    with pytest.raises(ValueError, match="topic"):
        Ros2Profile(scan_topic="/scan")


def test_the_wires_carry_scans():
    scan = lds_scan(robot=4)
    ros = Ros2Wire.for_distro("humble")
    assert (ros.scan_key(4), ros.scan_key("*"), ros.robot_of("tb3_4/scan")) == ("tb3_4/scan", "tb3_$*/scan", 4)
    back = ros.scan_decoder("tb3_4/scan", ros.scan_encoder(scan))
    assert (back.robot, back.stamp, back.ranges) == (4, scan.stamp, scan.ranges)
    with pytest.raises(Ros2DecodeError, match="names no robot"):
        ros.scan_decoder("hsi/robot/4/scan", ros.scan_encoder(scan))
    native = NativeWire(Keys())
    assert native.scan_key(4) == Keys().scan(4) == "hsi/robot/4/scan" and native.scan_encoder is None
    assert native.scan_decoder(native.scan_key(4), scan.encode()) == scan
    split = SplitWire(odom=native, cmd_vel=ros)  # the tracker's odometry, the robot's own scanner
    assert split.scan_key(4) == "tb3_4/scan" and split.scan_decoder == ros.scan_decoder
    assert split.scan_decoder("tb3_4/scan", split.scan_encoder(scan)).ranges == scan.ranges


def test_scans_on_a_bus_speak_cdr():
    from hsi.transport import MemoryBus

    wire = Ros2Wire.for_distro("jazzy")
    bus = MemoryBus()
    raw = []
    bus.hub.add(wire.scan_key("*"), lambda key, payload: raw.append((key, payload)))
    inbox = bus.subscribe({wire.scan_key("*"): wire.scan_decoder})
    scan = lds_scan(robot=2)
    bus.put(wire.scan_key(2), scan, wire.scan_encoder)
    bus.put_bytes(wire.scan_key(1), CDR_LE + b"garbage")  # dropped and counted
    assert raw[0][0] == "tb3_2/scan"
    assert np.array_equal(get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(raw[0][1], LASER_SCAN).ranges, scan.array)
    key, got = inbox.get_nowait()
    assert (key, got.robot, got.ranges) == ("tb3_2/scan", 2, scan.ranges)
    assert inbox.get_nowait() is None and bus.stats.invalid["tb3_1/scan"] == 1
