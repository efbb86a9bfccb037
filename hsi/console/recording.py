"""Recordings: every message of a run in an MCAP file that Foxglove opens, and what a file says.

    McapRecorder(path).run(bus, keys, clock)   # a component: subscribes to everything, writes run.mcap
    read_recording(path)                        # -> [Recorded(topic, t, payload)], oldest first
    summarise_recording(path)                   # the run's summary, made again from the file (`hsi.report`)

One MCAP channel per key (topic ``/<key>``, e.g. ``/hsi/robot/0/odom``), JSON-encoded, each
with the JSON schema of its pydantic message, so Foxglove's Raw Messages and Plot panels read
every field. Derived channels use schemas Foxglove knows so its 3D and Image panels show
them without configuration: ``/hsi/robot/<id>/pose`` (``foxglove.PoseInFrame``, frame
``world``, from each odometry message), ``/hsi/robot/<id>/twist`` (ROS 2's
``geometry_msgs/msg/Twist``, CDR, from each velocity command) and ``/hsi/operator/frame`` (``foxglove.CompressedImage``,
the operator's JPEG, base64 as Foxglove's JSON encoding wants bytes). Liveliness changes are on
``/hsi/alive`` (`Presence`). Log time is the run's clock in nanoseconds: simulated seconds from
0 on the simulated clock, Unix time on the wall clock.

Onboard perception: the votes (``/hsi/robot/<id>/vote``, `Gossip`), the decisions (``.../decision``,
also recorded with central perception) and the hand (``/hsi/operator/hand``) are recorded as
they are. The robots' camera frames (``.../camera``, `CameraFrame`, ~2 KB JPEG at 15 Hz per
robot) are bounded: only robots 0..`CAMERAS`-1, and at most `CAMERA_HZ` frames a second per
robot (on the run's clock), each also as ``/hsi/robot/<id>/image`` (``foxglove.CompressedImage``,
frames with the hand in sight) for Foxglove's Image panel: at most 12 x 5 frames a second
however big the swarm.

Foxglove's own schemas, protobuf-encoded, beside those: the live view's channels
(`hsi.foxglove.view`: ``/hsi/scene``, ``/hsi/tf``, ``/hsi/robot/<id>/laser``,
``/hsi/operator/image``, ``/hsi/log``), made from the same messages at the same rate on the
run's clock, so that the recording opens in Foxglove's 3D panel with nothing to set up
(`hsi.foxglove.view.FoxgloveView`; ``foxglove=False`` leaves them out).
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

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from hsi.clock import Clock
from hsi.messages import Message
from hsi.report import RunReport, Setup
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


CAMERAS = 12
"""Robots whose camera frames are recorded: ids 0..CAMERAS-1."""
CAMERA_HZ = 5.0
"""Camera frames recorded per robot and second of the run's clock, at most."""


def twist_cdr(v: float, omega: float) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<6d", v, 0.0, 0.0, 0.0, 0.0, omega)


def _ns(t: float) -> int:
    return max(0, int(round(t * 1e9)))


def _stamp(t: float) -> dict:
    ns = _ns(t)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


class McapRecorder:
    """Writes what it hears on the bus to ``path`` until cancelled (then drains and closes the file)."""

    def __init__(self, path: Path, *, frames: bool = True, foxglove: bool = True) -> None:
        self.path = Path(path)
        self.frames = frames
        self.foxglove = foxglove
        self.counts: Counter[str] = Counter()  # topic -> messages written

    async def run(self, bus: Bus, keys: Keys, clock: Clock) -> None:
        raw = lambda _key, payload: payload  # noqa: E731 (kept as bytes: written as received)
        # every kind published on the bus (the map is queried, presence watched, frames optional);
        # the vectorised kernel's batches as messages: a bus hands them over as they are, where
        # raw bytes above 64 KiB (1000 robots' odometry) would be dropped as too big for a message
        topics = {k.expr: k.message if k.name in BATCHES else raw for k in keys.kinds().values()
                  if k.name not in ("map", "presence", "camera") and (self.frames or k.name != "frame")}
        if self.frames:  # the first robots' cameras only, each on its own key (the others are never heard)
            topics |= {keys.camera(i): raw for i in range(CAMERAS)}
        camera_kept: dict[int, float] = {}  # robot -> stamp of its last camera frame recorded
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

        view = None
        if self.foxglove:
            from hsi.foxglove.view import FoxgloveView, SHOWN

            view = FoxgloveView(keys)

        def foxglove_feed(kind: str, key: str, o: object) -> None:
            """The Foxglove view's share of a message (a malformed one shows nothing)."""
            if view is not None and kind in SHOWN:
                try:
                    view.feed(kind, key, o)
                except (ValueError, KeyError, TypeError):
                    return

        def foxglove_out(now: float, *, logs_only: bool = False) -> None:
            """What the view has due at ``now``: on each world status (once per odometry tick, after
            the tick's odometry: the scene at 10 Hz of the run's clock), and the log as it comes."""
            if view is None or not view.due(now):
                return
            for topic, message in (view.take_logs() if logs_only else view.take(now)):
                schema = message.get_schema()
                name = schema.name
                if name not in schemas:
                    schemas[name] = w.register_schema(name=name, encoding=schema.encoding, data=schema.data)
                if topic not in channels:
                    channels[topic] = w.register_channel(topic=topic, message_encoding="protobuf", schema_id=schemas[name])
                ns = _ns(now)
                w.add_message(channel_id=channels[topic], log_time=ns, publish_time=ns, data=message.encode(),
                              sequence=self.counts[topic])
                self.counts[topic] += 1

        def pose(robot: int, t: float, x: float, y: float, theta: float) -> None:
            half = 0.5 * theta
            p = {"timestamp": _stamp(t), "frame_id": "world", "pose": {
                "position": {"x": x, "y": y, "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}}}
            write(f"/{keys.prefix}/robot/{robot}/pose", "foxglove.PoseInFrame", POSE_IN_FRAME, t, json.dumps(p).encode())

        def twist(robot: int, t: float, v: float, omega: float) -> None:
            write(f"/{keys.prefix}/robot/{robot}/twist", "geometry_msgs/msg/Twist", TWIST_MSG, t, twist_cdr(v, omega))

        def derived(kind: str, key: str, o: dict, t: float) -> None:
            """Foxglove's poses and twists: from each robot's odometry and commands, and from every
            entry of the vectorised kernel's batches."""
            if kind == "odom":
                pose(keys.robot_of(key), t, float(o["x"]), float(o["y"]), float(o["theta"]))
            elif kind == "cmd_vel":
                twist(keys.robot_of(key), t, float(o["v"]), float(o["omega"]))
            elif kind == "odom_batch":
                for r, x, y, th in zip(o["robot"], o["x"], o["y"], o["theta"], strict=True):
                    pose(int(r), t, float(x), float(y), float(th))
            elif kind == "cmd_vel_batch":
                for r, st, v, w in zip(o["robot"], o["stamp"], o["v"], o["omega"], strict=True):
                    st = float(st)
                    twist(int(r), st if math.isfinite(st) else t, float(v), float(w))

        def camera(key: str, payload: bytes, now: float) -> None:
            """A robot's camera frame, at most `CAMERA_HZ` per robot; also as a Foxglove image."""
            try:
                o = json.loads(payload)
                robot, t = int(o["robot"]), float(o["stamp"])
                if robot != keys.robot_of(key) or not math.isfinite(t):
                    raise ValueError("not this robot's frame")
                jpeg = base64.urlsafe_b64decode(o.get("jpeg", ""))  # (pydantic's JSON bytes: URL-safe base64)
            except (ValueError, KeyError, TypeError):
                write("/" + key, "CameraFrame", keys.kinds()["camera"].message, now, payload)  # as received (malformed)
                return
            if t < camera_kept.get(robot, -math.inf) + 1.0 / CAMERA_HZ - 1e-9:
                return
            camera_kept[robot] = t
            write("/" + key, "CameraFrame", keys.kinds()["camera"].message, t, payload)
            if jpeg:
                image = {"timestamp": _stamp(t), "frame_id": f"robot_{robot}_camera", "format": "jpeg",
                         "data": base64.b64encode(jpeg).decode()}  # (Foxglove's: the standard alphabet)
                write(f"/{keys.prefix}/robot/{robot}/image", "foxglove.CompressedImage", COMPRESSED_IMAGE, t,
                      json.dumps(image).encode())

        def one(key: str, payload: bytes, now: float) -> None:
            kind = keys.kind(key)
            if kind is None or kind.name in ("map", "presence"):
                return
            if kind.name == "camera":
                camera(key, payload, now)
                return
            if kind.name == "frame":
                image = {"timestamp": _stamp(now), "frame_id": "operator", "format": "jpeg",
                         "data": base64.b64encode(payload).decode()}
                write("/" + key, "foxglove.CompressedImage", COMPRESSED_IMAGE, now, json.dumps(image).encode())
                foxglove_feed("frame", key, payload)
                return
            try:  # the message's own stamp is its time on the run's clock (a command batch's: its newest entry's)
                o = json.loads(payload)
                stamp = o["stamp"]
                t = float(max(stamp, default=now) if isinstance(stamp, list) else stamp)
                t = t if math.isfinite(t) else now
            except (ValueError, KeyError, TypeError):
                o, t = None, now  # recorded as received (malformed), at the time it arrived
            write("/" + key, kind.message.__name__, kind.message, t, payload)
            if isinstance(o, dict):
                foxglove_feed(kind.name, key, o)
                if kind.name == "world_status":
                    foxglove_out(t)
                try:
                    derived(kind.name, key, o, t)
                except (ValueError, KeyError, TypeError):
                    return  # a malformed message has no derived channel

        world_up = asyncio.Event()  # the world's presence seen: its map is served from then on

        def drain() -> None:
            now = clock.now()
            while (item := presence.get_nowait()) is not None:
                write("/" + keys.alive("").rstrip("/"), "Presence", Presence, now, item[1].encode())
                if item[1].key == keys.alive("world") and item[1].alive:
                    world_up.set()
            while inbox.pending():
                item = inbox.get_nowait()
                if item is not None:
                    one(item[0], item[1] if isinstance(item[1], bytes) else item[1].encode(), now)
            foxglove_out(now, logs_only=True)

        async def fetch_map() -> None:  # the world's map, so a replay can draw it
            while True:
                for payload in await bus.query(keys.world_config, timeout_s=1.0):
                    try:
                        json.loads(payload)
                    except ValueError:
                        continue
                    write("/" + keys.world_config, "hsi.WorldMap", {"type": "object"}, clock.now(), payload)
                    foxglove_feed("map", keys.world_config, json.loads(payload))
                    return
                # asked again when the world comes up (it serves its map as it declares its
                # presence), and every 0.5 s while it is up and the answer is not in yet
                try:
                    async with asyncio.timeout(0.5):
                        await world_up.wait()
                except TimeoutError:
                    pass
                if world_up.is_set():
                    await asyncio.sleep(0.01)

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


def decode(record: Recorded, keys: Keys = Keys()) -> tuple[str, object] | None:
    """A recorded message as the console takes it: (key, message), ("frame", JPEG bytes),
    ("map", dict), or None for derived channels (poses, twists) and unknown topics."""
    key = record.topic.removeprefix("/")
    kind = keys.kind(key)
    if kind is None:
        return None
    if kind.name == "frame":
        return "frame", base64.b64decode(json.loads(record.data)["data"])
    if kind.name == "map":
        return "map", json.loads(record.data)
    return key, kind.message.model_validate_json(record.data)


def summarise_recording(path: Path, prefix: str = "hsi") -> dict:
    """The run's summary made again from a recording: every message in it fed, in log-time order,
    into the run's report (`hsi.report.RunReport`, set up from the recorded map: the same figures
    as the run's own summary), and what only the file says: ``messages`` (per kind, `Keys.kind`),
    ``duration_s``, ``robots`` heard when the map does not say, ``interventions`` (the safety
    filters', as the robots' latest states say) and ``malformed_messages`` (recorded as received,
    left out of the figures, as the run left them out).

    The outcome is the world's, from its last `WorldStatus` (``ended``: whether that was its
    final one); the applied sequences come from the robots' decisions, else from their last
    published states (the run itself also asks every robot at the end: a command that changed
    nothing in a robot's state publishes none)."""
    records = read_recording(path)
    keys = Keys(prefix)
    world_map = next((json.loads(r.data) for r in records if r.topic == "/" + keys.world_config), {})
    report = RunReport(Setup.from_map(world_map), keys=keys)
    counts: Counter[str] = Counter()
    robots: set[int] = set()  # heard in the odometry
    malformed = 0
    for r in records:
        key = r.topic.removeprefix("/")
        k = keys.kind(key)
        if k is None or k.name == "map":
            continue  # derived channels (poses, twists) and the world's map are no messages of the run
        counts[k.name] += 1
        if k.name not in FED:
            continue
        try:
            msg = k.message.model_validate_json(r.data)
        except ValueError:
            malformed += 1  # recorded as received; the run dropped it too
            continue
        if k.name == "odom":
            robots.add(msg.robot)
        elif k.name == "odom_batch":
            robots.update(msg.robot)
        report.feed(key, msg)
    figures = report.figures()
    return figures | {
        "robots": figures["robots"] if report.setup.robots is not None else len(robots),
        "messages": dict(sorted(counts.items())),
        "duration_s": round(records[-1].t - records[0].t, 3) if records else 0.0,
        "interventions": figures["safety"]["interventions"],
        "malformed_messages": malformed,
    }


BATCHES = {"odom_batch", "cmd_vel_batch", "scan_batch"}
"""The kinds the recorder takes as messages, not bytes (see `McapRecorder.run`)."""

FED = {"gesture", "estop", "resume", "state", "decision", "hand", "vote", "odom", "odom_batch", "world_status"}
"""The kinds of message the run's report folds (`hsi.report.RunReport.feed`)."""
