"""Every decoder of every key, fed hostile payloads: each bad one raises the decoder's one
error type (which the inbox counts and drops), nothing else escapes, and no decoded message
carries a non-finite number."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from hsi.messages import Message
from hsi.transport.base import decoder_for
from hsi.transport.ros2 import Ros2DecodeError, Ros2Profile, Ros2Wire
from tests.fuzz.budget import FUZZ
from tests.fuzz.payloads import (
    CATEGORIES, SPECS, any_ros_odometry, any_ros_twist, bad, cut_or_flip, keys_for, mutated, ros_odometry, ros_twist,
)

DECODABLE = [c for c in CATEGORIES if c != "oversized"]  # the inbox refuses those before decoding


def numbers(msg: Message) -> list[float]:
    return [v for v in msg.model_dump().values() if isinstance(v, (int, float)) and not isinstance(v, bool)]


@pytest.mark.parametrize("name", sorted(SPECS))
@pytest.mark.parametrize("category", DECODABLE)
def test_each_kind_of_bad_json_is_refused_with_a_validation_error(name, category):
    spec = SPECS[name]
    decode = decoder_for(spec.cls)

    @FUZZ

    @given(CATEGORIES[category](spec))
    def check(payload):
        with pytest.raises(ValidationError):
            decode(keys_for(name), payload)

    check()


@pytest.mark.parametrize("name", sorted(SPECS))
def test_any_bytes_decode_to_a_finite_message_or_a_validation_error(name):
    spec = SPECS[name]
    decode = decoder_for(spec.cls)

    @FUZZ

    @given(st.one_of(st.binary(max_size=512), mutated(spec), bad(spec, oversized=False)))
    def check(payload):
        try:
            msg = decode(keys_for(name), payload)
        except ValidationError:
            return
        assert all(math.isfinite(x) for x in numbers(msg)), msg

    check()


@pytest.mark.parametrize("name", sorted(SPECS))
def test_valid_messages_round_trip(name):
    spec = SPECS[name]
    decode = decoder_for(spec.cls)

    @FUZZ

    @given(spec.valid)
    def check(msg):
        assert decode(keys_for(name), msg.encode()) == msg

    check()


PROFILES = [Ros2Profile(distro="humble"), Ros2Profile(distro="jazzy")]


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.distro)
def test_ros2_odometry_with_any_numbers_is_finite_or_refused(profile):
    """Every float of the CDR may be NaN, infinite or huge, the stamp any int32/uint32 pair:
    the decoder answers a finite Odom or its one error type, and refuses exactly the
    non-finite inputs, the zero quaternion and a nanosecond field of a second or more."""
    wire = Ros2Wire(profile)

    @FUZZ

    @given(any_ros_odometry(profile))
    def check(case):
        n, payload = case
        floats = [*n["position"], *n["quaternion"], *n["twist"]]
        broken = (not all(math.isfinite(f) for f in floats) or n["stamp"][1] >= 10**9
                  or sum(q * q for q in n["quaternion"]) < 1e-12)
        try:
            odom = wire.odom_decoder(wire.odom_key(3), payload)
        except Ros2DecodeError:
            assert broken, n
            return
        assert not broken, (n, odom)
        assert odom.robot == 3 and all(math.isfinite(x) for x in numbers(odom))

    check()


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.distro)
def test_ros2_cmd_vel_with_any_numbers_is_finite_or_refused(profile):
    wire = Ros2Wire(profile)

    @FUZZ

    @given(any_ros_twist(profile))
    def check(case):
        n, payload = case
        broken = not (math.isfinite(n["v"]) and math.isfinite(n["omega"]))
        if profile.twist_type.endswith("TwistStamped"):
            broken = broken or n["stamp"][1] >= 10**9
        try:
            cmd = wire.cmd_vel_decoder(wire.cmd_vel_key(1), payload)
        except Ros2DecodeError:
            assert broken, n
            return
        assert not broken, (n, cmd)
        assert cmd.robot == 1 and all(math.isfinite(x) for x in numbers(cmd))

    check()


@pytest.mark.parametrize("profile", PROFILES, ids=lambda p: p.distro)
def test_ros2_decoders_raise_only_their_error_on_any_bytes(profile):
    wire = Ros2Wire(profile)
    valid_odom = st.just(ros_odometry(profile, stamp=(5, 0), position=(1.0, 2.0)))
    valid_twist = st.just(ros_twist(profile, v=0.1, omega=0.2, stamp=(5, 0)))

    @FUZZ

    @given(st.one_of(st.binary(max_size=1024), cut_or_flip(valid_odom), cut_or_flip(valid_twist)))
    def check(payload):
        for decode, key in ((wire.odom_decoder, wire.odom_key(0)), (wire.cmd_vel_decoder, wire.cmd_vel_key(0))):
            try:
                msg = decode(key, payload)
            except Ros2DecodeError:
                continue
            assert all(math.isfinite(x) for x in numbers(msg))

    check()


@pytest.mark.parametrize("key", ["tb3_x/odom", "tb3_/odom", "tb3_99999999999999999999/odom", "tb3_²/odom", "tb3_0/odom/extra",
                                 "other/odom"])
def test_a_ros2_key_that_names_no_robot_of_the_profile_is_refused(key):
    wire = Ros2Wire()
    with pytest.raises(Ros2DecodeError):
        wire.odom_decoder(key, ros_odometry(Ros2Profile(), stamp=(1, 0)))


@pytest.mark.parametrize("key", ["hsi/robot/²/odom", "hsi/robot/9999999/odom", "hsi/robot/-1/odom", "hsi/robot/ 1/odom"])
def test_a_robot_key_with_no_ascii_id_names_no_robot(key):
    from hsi.transport.keys import Keys

    assert Keys().robot_of(key) is None
