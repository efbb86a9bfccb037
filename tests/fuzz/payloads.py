"""Hypothesis strategies for hostile payloads on every key of the bus (tests and
``scripts/bench_security.py`` share them).

Every strategy named ``bad_*`` yields payloads that are wrong *by construction* (the reason is
in the strategy, not in what the decoder says), so a test can require each one to be dropped
and counted. `valid` yields well-formed messages; `anything` yields bytes of no known kind.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Callable

from hypothesis import strategies as st

from hsi.messages import MAX_ROBOT_ID, MAX_SEQ, CmdVel, GestureEvent, Message, Mode, Odom, RobotState
from hsi.transport.base import MAX_PAYLOAD
from hsi.transport.keys import Keys

K = Keys()
finite = st.floats(allow_nan=False, allow_infinity=False)
small = st.floats(-1e3, 1e3, allow_nan=False)
robot_id = st.integers(0, MAX_ROBOT_ID)


@dataclass(frozen=True)
class Spec:
    """One kind of message: its class, a strategy of valid instances, and its fields by type."""

    cls: type[Message]
    valid: st.SearchStrategy
    floats: tuple[str, ...]
    ints: dict[str, tuple[int, int]]  # field -> (min, max) allowed
    strs: dict[str, int]  # field -> max length
    choices: tuple[str, ...] = ()  # fields whose value must be one of a set

    @property
    def required(self) -> tuple[str, ...]:
        return tuple(n for n, f in self.cls.model_fields.items() if f.is_required())


SPECS = {
    "odom": Spec(Odom, st.builds(Odom, robot=robot_id, stamp=finite, x=finite, y=finite, theta=finite, v=finite, omega=finite),
                 ("stamp", "x", "y", "theta", "v", "omega"), {"robot": (0, MAX_ROBOT_ID)}, {}),
    "cmd_vel": Spec(CmdVel, st.builds(CmdVel, robot=robot_id, stamp=finite, v=finite, omega=finite),
                    ("stamp", "v", "omega"), {"robot": (0, MAX_ROBOT_ID)}, {}),
    "gesture": Spec(GestureEvent, st.builds(GestureEvent, gesture=st.sampled_from(["C", "Fist", "L", "Ok", "Palm", "Peace", "None"]),
                                            stamp=finite, seq=st.integers(0, MAX_SEQ), confidence=st.floats(0, 1),
                                            source=st.text(max_size=64)),
                    ("stamp", "confidence"), {"seq": (0, MAX_SEQ)}, {"source": 64}, ("gesture",)),
    "state": Spec(RobotState, st.builds(RobotState, robot=robot_id, stamp=finite, mode=st.sampled_from(list(Mode)),
                                        cohesion_step=st.integers(-10_000, 10_000), spacing=finite,
                                        waypoint=st.integers(0, 1_000_000), x=finite, y=finite, cause=st.text(max_size=64),
                                        rejected_odom=st.integers(0, MAX_SEQ)),
                  ("stamp", "spacing", "x", "y"), {"robot": (0, MAX_ROBOT_ID), "cohesion_step": (-10_000, 10_000),
                                                   "waypoint": (0, 1_000_000), "rejected_odom": (0, MAX_SEQ)},
                  {"cause": 64}, ("mode",)),
}
"""The JSON messages of the key space, by the name of the key that carries them."""


def keys_for(name: str, robot: int = 0) -> str:
    return {"odom": K.odom(robot), "cmd_vel": K.cmd_vel(robot), "gesture": K.gesture, "state": K.state(robot)}[name]


def encode(d: dict) -> bytes:
    """Compact JSON; ``float('nan')`` and infinities become the tokens ``NaN``/``Infinity``."""
    return json.dumps(d, separators=(",", ":"), allow_nan=True).encode()


def as_dict(msg: Message) -> dict:
    return json.loads(msg.model_dump_json())


# -- wrong by construction ----------------------------------------------------------------
def bad_not_json_object() -> st.SearchStrategy[bytes]:
    """Random bytes that do not begin (after JSON whitespace) with ``{``: never a JSON object."""
    return st.binary(max_size=256).filter(lambda b: not b.lstrip().startswith(b"{"))


def bad_truncated(spec: Spec) -> st.SearchStrategy[bytes]:
    """A strict prefix of a compact encoding: its closing brace is missing."""
    return spec.valid.flatmap(lambda m: st.integers(0, len(m.encode()) - 1).map(lambda n, b=m.encode(): b[:n]))


def bad_oversized(spec: Spec) -> st.SearchStrategy[bytes]:
    """A valid message padded with whitespace beyond `MAX_PAYLOAD` (valid JSON, too big to read)."""
    return st.tuples(spec.valid, st.integers(1, 4096)).map(lambda t: t[0].encode() + b" " * (MAX_PAYLOAD + t[1]))


def bad_shape(spec: Spec) -> st.SearchStrategy[bytes]:
    """Valid JSON, wrong shape: not an object, a required field missing, or the fields nested."""
    top = st.one_of(st.lists(st.integers(), max_size=4), st.integers(), st.text(max_size=8), st.none(), st.booleans())
    missing = st.tuples(spec.valid, st.sampled_from(spec.required)).map(
        lambda t: {k: v for k, v in as_dict(t[0]).items() if k != t[1]})
    nested = spec.valid.map(lambda m: {"msg": as_dict(m)})
    return st.one_of(top.map(lambda v: encode(v)), missing.map(encode), nested.map(encode))


def _replace(spec: Spec, values: dict[str, st.SearchStrategy]) -> st.SearchStrategy[bytes]:
    """A valid message with one field (a key of ``values``) given a value drawn from its strategy."""
    field = st.sampled_from(sorted(values))
    return st.tuples(spec.valid, field).flatmap(
        lambda t: values[t[1]].map(lambda v, d=as_dict(t[0]), f=t[1]: encode(d | {f: v})))


_no_number = st.text(alphabet="xyz_ -/", max_size=8)  # no float or int parses from it


def bad_types(spec: Spec) -> st.SearchStrategy[bytes]:
    """One field of a wrong JSON type: a number field given a string, bool, list, object or null;
    a string field given a number; a choice given something not in its set."""
    not_number = st.one_of(_no_number, st.booleans(), st.lists(st.integers(), max_size=2), st.just({}), st.none(),
                           st.floats(0, 1).map(str))  # a number in a string: strict JSON refuses it
    values = {f: not_number for f in spec.floats}
    values |= {f: st.one_of(not_number, st.floats(0.1, 0.9).map(lambda x: x + 1)) for f in spec.ints}  # 1.5 is no int
    values |= {f: st.one_of(st.integers(), st.lists(st.text(max_size=2), max_size=2), st.none()) for f in spec.strs}
    values |= {f: st.one_of(_no_number, st.integers(), st.none()) for f in spec.choices}
    return _replace(spec, values)


def bad_non_finite(spec: Spec) -> st.SearchStrategy[bytes]:
    """One number field is NaN, +-Infinity (as JSON tokens, as 1e999, or as strings)."""
    token = st.sampled_from([math.nan, math.inf, -math.inf])
    as_text = st.sampled_from(["NaN", "nan", "Infinity", "-Infinity", "inf", "-inf"])
    raw = st.tuples(spec.valid, st.sampled_from(spec.floats), st.sampled_from(["1e999", "-1e999", "1e400"])).map(
        lambda t: encode(as_dict(t[0]) | {t[1]: "@@"}).replace(b'"@@"', t[2].encode()))
    return st.one_of(_replace(spec, {f: token for f in spec.floats}), _replace(spec, {f: as_text for f in spec.floats}), raw)


def bad_huge(spec: Spec) -> st.SearchStrategy[bytes]:
    """An integer beyond its field's bounds (up to 400 digits), or a string beyond its length."""
    values = {f: st.one_of(st.integers(hi + 1, 10**400), st.integers(-(10**400), lo - 1)) for f, (lo, hi) in spec.ints.items()}
    values |= {f: st.integers(n + 1, 5000).map(lambda k: "x" * k) for f, n in spec.strs.items()}
    if "confidence" in spec.floats:
        values["confidence"] = st.floats(1.0, 1e300, exclude_min=True)
    return _replace(spec, values)


def bad_unknown_field(spec: Spec) -> st.SearchStrategy[bytes]:
    extra = st.text(min_size=1, max_size=12).filter(lambda k: k not in spec.cls.model_fields)
    return st.tuples(spec.valid, extra, st.integers()).map(lambda t: encode(as_dict(t[0]) | {t[1]: t[2]}))


CATEGORIES: dict[str, Callable[[Spec], st.SearchStrategy[bytes]]] = {
    "not_json": lambda spec: bad_not_json_object(),
    "truncated": bad_truncated,
    "oversized": bad_oversized,
    "shape": bad_shape,
    "types": bad_types,
    "non_finite": bad_non_finite,
    "huge": bad_huge,
    "unknown_field": bad_unknown_field,
}


def bad(spec: Spec, *, oversized: bool = True) -> st.SearchStrategy[bytes]:
    """Any payload that is wrong by construction, of every category (``oversized`` ones are
    refused by the inbox, not by the decoder)."""
    return st.one_of(*(make(spec) for name, make in CATEGORIES.items() if oversized or name != "oversized"))


def mutated(spec: Spec) -> st.SearchStrategy[bytes]:
    """A valid encoding with bytes flipped, inserted or cut: may or may not still be valid."""
    def mutate(b: bytes, edits: list[tuple[int, int, int]]) -> bytes:
        out = bytearray(b)
        for kind, pos, val in edits:
            pos = pos % (len(out) + 1)
            if kind == 0 and pos < len(out):
                out[pos] = val
            elif kind == 1:
                out.insert(pos, val)
            elif pos < len(out):
                del out[pos]
        return bytes(out)

    edit = st.tuples(st.integers(0, 2), st.integers(0, 10**6), st.integers(0, 255))
    return st.tuples(spec.valid, st.lists(edit, min_size=1, max_size=6)).map(lambda t: mutate(t[0].encode(), t[1]))


# -- ROS 2 CDR (zenoh-bridge-ros2dds payloads) ---------------------------------------------
any_float = st.floats()  # NaN and infinities included
int32 = st.integers(-(2**31), 2**31 - 1)
uint32 = st.integers(0, 2**32 - 1)


def ros_odometry(profile, *, stamp=(0, 0), position=(0.0, 0.0), quaternion=(0.0, 0.0, 0.0, 1.0), twist=(0.0, 0.0)) -> bytes:
    """The CDR of a nav_msgs/Odometry with exactly these numbers (any float, any stamp fields)."""
    from hsi.transport.ros2 import ODOMETRY, TWIST, typestore

    import numpy as np

    t = typestore(profile.distro).types
    vec = t["geometry_msgs/msg/Vector3"]
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=stamp[0], nanosec=stamp[1]), frame_id="odom")
    msg = t[ODOMETRY](
        header=header, child_frame_id="base_footprint",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=position[0], y=position[1], z=0.0),
                                             orientation=t["geometry_msgs/msg/Quaternion"](x=quaternion[0], y=quaternion[1], z=quaternion[2], w=quaternion[3])),
            covariance=np.zeros(36, dtype=np.float64)),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t[TWIST](linear=vec(x=twist[0], y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=twist[1])),
            covariance=np.zeros(36, dtype=np.float64)),
    )
    return bytes(typestore(profile.distro).serialize_cdr(msg, ODOMETRY))


def ros_twist(profile, *, v=0.0, omega=0.0, stamp=(0, 0)) -> bytes:
    """The CDR of the profile's cmd_vel type (Twist or TwistStamped) with exactly these numbers."""
    from hsi.transport.ros2 import TWIST, TWIST_STAMPED, typestore

    t = typestore(profile.distro).types
    vec = t["geometry_msgs/msg/Vector3"]
    twist = t[TWIST](linear=vec(x=v, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=omega))
    if profile.twist_type == TWIST_STAMPED:
        header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=stamp[0], nanosec=stamp[1]), frame_id="")
        twist = t[TWIST_STAMPED](header=header, twist=twist)
    return bytes(typestore(profile.distro).serialize_cdr(twist, profile.twist_type))


def any_ros_odometry(profile) -> st.SearchStrategy[tuple[dict, bytes]]:
    """(the numbers, the CDR) of Odometry messages with any floats and any stamp fields."""
    numbers = st.fixed_dictionaries({
        "stamp": st.tuples(int32, uint32), "position": st.tuples(any_float, any_float),
        "quaternion": st.tuples(any_float, any_float, any_float, any_float), "twist": st.tuples(any_float, any_float)})
    return numbers.map(lambda n: (n, ros_odometry(profile, **n)))


def any_ros_twist(profile) -> st.SearchStrategy[tuple[dict, bytes]]:
    numbers = st.fixed_dictionaries({"v": any_float, "omega": any_float, "stamp": st.tuples(int32, uint32)})
    return numbers.map(lambda n: (n, ros_twist(profile, **n)))


def cut_or_flip(valid: st.SearchStrategy[bytes]) -> st.SearchStrategy[bytes]:
    """A valid CDR payload truncated, extended with junk, or with bytes flipped."""
    def edit(b: bytes, kind: int, pos: int, junk: bytes) -> bytes:
        pos %= max(1, len(b))
        if kind == 0:
            return b[:pos]
        if kind == 1:
            return b + junk
        out = bytearray(b)
        for i, j in enumerate(junk[:8]):
            out[(pos + i) % len(out)] = j
        return bytes(out)

    return st.tuples(valid, st.integers(0, 2), st.integers(0, 10**6), st.binary(min_size=1, max_size=64)).map(lambda t: edit(*t))
