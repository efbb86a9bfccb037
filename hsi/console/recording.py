"""Recordings: every message of a run in an MCAP file that Foxglove opens, and what a file says.

    McapRecorder(path).run(bus, keys, clock)   # a component: subscribes to everything, writes run.mcap
    read_recording(path)                        # -> [Recorded(topic, t, payload)], oldest first
    summarise_recording(path)                   # the run's summary, recomputed from the file

One MCAP channel per key (topic ``/<key>``, e.g. ``/hsi/robot/0/odom``), JSON-encoded, each
with the JSON schema of its pydantic message, so Foxglove's Raw Messages and Plot panels read
every field. Derived channels use schemas Foxglove knows so its 3D and Image panels show
them without configuration: ``/hsi/robot/<id>/pose`` (``foxglove.PoseInFrame``, frame
``world``, from each odometry message), ``/hsi/robot/<id>/twist`` (ROS 2's
``geometry_msgs/msg/Twist``, CDR, from each velocity command) and ``/hsi/operator/frame`` (``foxglove.CompressedImage``,
the operator's JPEG, base64 as Foxglove's JSON encoding wants bytes). Liveliness changes are on
``/hsi/alive`` (`Presence`). Log time is the run's clock in nanoseconds: simulated seconds from
0 on the simulated clock, Unix time on the wall clock.
"""

from __future__ import annotations

import asyncio
import base64
import json
import math
import struct
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from hsi.clock import Clock
from hsi.messages import CmdVel, CmdVelBatch, EyesView, GestureEvent, Message, Odom, OdomBatch, RobotState, WorldStatus
from hsi.transport import Bus, Keys
from hsi.transport.base import Presence

POSE_IN_FRAME = {
    "title": "foxglove.PoseInFrame", "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "pose": {"type": "object", "properties": {
            "position": {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}},
            "orientation": {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}}},
    },
}
COMPRESSED_IMAGE = {
    "title": "foxglove.CompressedImage", "type": "object",
    "properties": {
        "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"},
    },
}


# ROS 2's geometry_msgs/msg/Twist as MCAP's ros2msg schema; CDR little-endian: a 4-byte
# encapsulation header, then six float64 (aligned to 8 from the header's end: no padding)
TWIST_MSG = """geometry_msgs/Vector3 linear
geometry_msgs/Vector3 angular
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""


def twist_cdr(v: float, omega: float) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<6d", v, 0.0, 0.0, 0.0, 0.0, omega)


def _ns(t: float) -> int:
    return max(0, int(round(t * 1e9)))


def _stamp(t: float) -> dict:
    ns = _ns(t)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


class McapRecorder:
    """Writes what it hears on the bus to ``path`` until cancelled (then drains and closes the file)."""

    def __init__(self, path: Path, *, frames: bool = True) -> None:
        self.path = Path(path)
        self.frames = frames
        self.counts: Counter[str] = Counter()  # topic -> messages written

    async def run(self, bus: Bus, keys: Keys, clock: Clock) -> None:
        raw = lambda _key, payload: payload  # noqa: E731 (kept as bytes: written as received)
        topics = dict.fromkeys([keys.gesture, keys.estop, keys.odom("*"), keys.cmd_vel("*"), keys.state("*"), keys.world_status,
                                keys.operator_eyes, keys.odom_batch, keys.cmd_vel_batch], raw)  # (batches: --agents vector)
        if self.frames:
            topics[keys.operator_frame] = raw
        inbox = bus.subscribe(topics, maxsize=1 << 16)
        presence = bus.watch_presence(keys.alive("**"))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        f = self.path.open("wb")
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile="", library="hsi")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}

        def channel(topic: str, schema_name: str, schema: dict | type[Message] | str) -> int:
            if topic not in channels:
                ros = isinstance(schema, str)  # a ROS 2 message definition: CDR-encoded messages
                if schema_name not in schemas:
                    body = schema.encode() if ros else json.dumps(
                        schema.model_json_schema() if isinstance(schema, type) else schema).encode()
                    schemas[schema_name] = w.register_schema(name=schema_name, encoding="ros2msg" if ros else "jsonschema",
                                                             data=body)
                channels[topic] = w.register_channel(topic=topic, message_encoding="cdr" if ros else "json",
                                                     schema_id=schemas[schema_name])
            return channels[topic]

        def write(topic: str, schema_name: str, schema: dict | type[Message] | str, t: float, data: bytes) -> None:
            ns = _ns(t)
            w.add_message(channel_id=channel(topic, schema_name, schema), log_time=ns, publish_time=ns, data=data,
                          sequence=self.counts[topic])
            self.counts[topic] += 1

        def classify(key: str) -> type[Message] | None:
            if key in (keys.gesture, keys.estop):
                return GestureEvent
            if key == keys.world_status:
                return WorldStatus
            if key == keys.operator_eyes:
                return EyesView
            if key in (keys.odom_batch, keys.cmd_vel_batch):
                return OdomBatch if key == keys.odom_batch else CmdVelBatch
            if keys.robot_of(key) is not None:
                return {"odom": Odom, "cmd_vel": CmdVel, "state": RobotState}.get(key.rsplit("/", 1)[-1])
            return None

        def one(key: str, payload: bytes, now: float) -> None:
            if key == keys.operator_frame:
                image = {"timestamp": _stamp(now), "frame_id": "operator", "format": "jpeg",
                         "data": base64.b64encode(payload).decode()}
                write("/" + key, "foxglove.CompressedImage", COMPRESSED_IMAGE, now, json.dumps(image).encode())
                return
            cls = classify(key)
            if cls is None:
                return
            try:  # the message's own stamp is its time on the run's clock
                o = json.loads(payload)
                t = float(o["stamp"])
                t = t if math.isfinite(t) else now
            except (ValueError, KeyError, TypeError):
                o, t = None, now  # recorded as received (malformed), at the time it arrived
            write("/" + key, cls.__name__, cls, t, payload)
            if cls is CmdVel and o is not None:
                try:
                    twist = twist_cdr(float(o["v"]), float(o["omega"]))
                except (ValueError, KeyError, TypeError):
                    return
                write("/" + key.rsplit("/", 1)[0] + "/twist", "geometry_msgs/msg/Twist", TWIST_MSG, t, twist)
            if cls is Odom and o is not None:
                try:
                    half = 0.5 * float(o["theta"])
                    pose = {"timestamp": _stamp(t), "frame_id": "world", "pose": {
                        "position": {"x": float(o["x"]), "y": float(o["y"]), "z": 0.0},
                        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}}}
                except (ValueError, KeyError, TypeError):
                    return
                write("/" + key.rsplit("/", 1)[0] + "/pose", "foxglove.PoseInFrame", POSE_IN_FRAME, t, json.dumps(pose).encode())

        def drain() -> None:
            now = clock.now()
            while (item := presence.get_nowait()) is not None:
                write("/" + keys.alive("").rstrip("/"), "Presence", Presence, now, item[1].encode())
            while inbox.pending():
                item = inbox.get_nowait()
                if item is not None:
                    one(item[0], item[1], now)

        async def fetch_map() -> None:  # the world's map, so a replay can draw it
            while True:
                for payload in await bus.query(keys.world_config, timeout_s=1.0):
                    try:
                        json.loads(payload)
                    except ValueError:
                        continue
                    write("/" + keys.world_config, "hsi.WorldMap", {"type": "object"}, clock.now(), payload)
                    return
                await asyncio.sleep(0.5)

        mapper = asyncio.create_task(fetch_map(), name="mcap-map")
        try:
            while True:
                await _wait_any(inbox, presence)
                drain()
        finally:
            mapper.cancel()
            try:
                drain()  # what arrived before the cancellation
            finally:
                inbox.close()
                presence.close()
                w.finish()
                f.close()


async def _wait_any(*inboxes) -> None:
    """Until any of ``inboxes`` has something (polled at 20 ms: a recorder need not wake per message)."""
    while not any(i.pending() for i in inboxes):
        await asyncio.sleep(0.02)


@dataclass(frozen=True)
class Recorded:
    """One recorded message: its topic (``/hsi/...``), log time (s on the run's clock) and payload."""

    topic: str
    t: float
    data: bytes


def read_recording(path: Path, *, topics: set[str] | None = None) -> list[Recorded]:
    """Every message in ``path`` (or those on ``topics``), in log-time order. `ValueError` (one
    line) when the file is not an MCAP recording."""
    try:
        with Path(path).open("rb") as f:
            reader = make_reader(f)
            out = [Recorded(ch.topic, m.log_time / 1e9, m.data)
                   for _, ch, m in reader.iter_messages(topics=list(topics) if topics else None, log_time_order=True)]
    except OSError as e:
        raise ValueError(f"cannot read {path}: {e.strerror or e}") from None
    except Exception as e:  # the mcap reader's errors for a damaged or foreign file
        raise ValueError(f"{path}: not a readable MCAP recording ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''})") from None
    return out


def iter_recording(records: list[Recorded], *, start: float | None = None) -> Iterator[Recorded]:
    """The records from log time ``start`` on (all by default), in order: replay's pure core."""
    for r in records:
        if start is None or r.t >= start:
            yield r


def decode(record: Recorded, keys: Keys = Keys()) -> tuple[str, object] | None:
    """A recorded message as the console takes it: (key, message), ("frame", JPEG bytes),
    ("map", dict), or None for derived channels (poses) and unknown topics."""
    key = record.topic.removeprefix("/")
    if key == keys.operator_frame:
        return "frame", base64.b64decode(json.loads(record.data)["data"])
    if key == keys.world_config:
        return "map", json.loads(record.data)
    if key == keys.alive("").rstrip("/"):
        return key, Presence.model_validate_json(record.data)
    cls = {keys.gesture: GestureEvent, keys.estop: GestureEvent, keys.world_status: WorldStatus,
           keys.operator_eyes: EyesView}.get(key)
    if cls is None and keys.robot_of(key) is not None:
        cls = {"odom": Odom, "cmd_vel": CmdVel, "state": RobotState}.get(key.rsplit("/", 1)[-1])
    return None if cls is None else (key, cls.model_validate_json(record.data))


def summarise_recording(path: Path, prefix: str = "hsi") -> dict:
    """The run's summary recomputed from a recording: gestures (each event once, in the order
    recorded), per-robot reached and the collision counters (the world's final `WorldStatus`),
    simulated time, robots, and messages per kind."""
    records = read_recording(path)
    keys = Keys(prefix)
    seen: set[tuple[str, int]] = set()
    gestures: list[str] = []
    counts: Counter[str] = Counter()
    robots: set[int] = set()
    last: WorldStatus | None = None
    for r in records:
        key = r.topic.removeprefix("/")
        kind = "gesture" if key == keys.gesture else "world_status" if key == keys.world_status else \
            "presence" if key == keys.alive("").rstrip("/") else "odom_batch" if key == keys.odom_batch else \
            "cmd_vel_batch" if key == keys.cmd_vel_batch else key.rsplit("/", 1)[-1]
        counts[kind] += 1
        if kind == "gesture":
            e = GestureEvent.model_validate_json(r.data)
            if (e.source, e.seq) not in seen:
                seen.add((e.source, e.seq))
                gestures.append(e.gesture)
        elif kind == "world_status":
            last = WorldStatus.model_validate_json(r.data)
        elif kind == "odom":
            robots.add(keys.robot_of(key))
        elif kind == "odom_batch":
            robots.update(json.loads(r.data).get("robot", []))
    counts.pop("pose", None)  # derived from odometry and commands, not messages of the run
    counts.pop("twist", None)
    counts.pop("config", None)
    summary = {
        "gestures": gestures, "robots": len(robots), "messages": dict(sorted(counts.items())),
        "duration_s": round(records[-1].t - records[0].t, 3) if records else 0.0,
        "gesture_events": len(seen),
    }
    if last is not None:
        summary |= {
            "ended": last.final, "reached": last.reached, "collisions": last.collisions,
            "collisions_by_kind": {"robot_wall": last.robot_wall, "robot_robot": last.robot_robot, "boundary": last.boundary},
            "min_clearance_m": last.min_clearance, "sim_time_s": round(last.sim_time_s, 3),
            "success": all(last.reached) and last.collisions == 0,
        }
    return summary
