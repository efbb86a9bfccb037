"""The swarm in Foxglove: what a client of the live server sees (connected as Foxglove connects:
the foxglove.sdk.v1 WebSocket protocol, every advertised channel subscribed, the advertised
protobuf schemas decoding the messages), the same channels in run.mcap, the view's rules, the
layouts, and the refusals."""

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from hsi.config import ConfigError, TransportConfig, load_world
from hsi.foxglove.live import FoxgloveOptions, LiveFoxglove, foxglove_options
from hsi.foxglove.view import FoxgloveView
from hsi.messages import Scan, ScanBatch
from hsi.nodes.run import RunOptions, run
from hsi.nodes.scenario import EyesChoice, foxglove_component, scripted_eyes
from hsi.transport import Keys
from tests.foxglove_client import FoxgloveClient

REPO = Path(__file__).resolve().parents[1]
SCHEMAS = {"/hsi/scene": "foxglove.SceneUpdate", "/hsi/tf": "foxglove.FrameTransforms", "/hsi/log": "foxglove.Log",
           "/hsi/operator/image": "foxglove.CompressedImage", "/hsi/robot/0/laser": "foxglove.LaserScan"}


_POOL, _FILES = descriptor_pool.DescriptorPool(), set()


def decoded(message):
    """An SDK message (which shows no fields) as its protobuf, through the schema it carries."""
    schema = message.get_schema()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        if file.name not in _FILES:
            _POOL.Add(file)
            _FILES.add(file.name)
    return message_factory.GetMessageClass(_POOL.FindMessageTypeByName(schema.name)).FromString(message.encode())


def yaw_of(q) -> float:
    return 2 * math.atan2(q.z, q.w)


def entities(scenes) -> dict:
    """Every entity seen, by id (its latest version)."""
    seen = {}
    for s in scenes:
        for e in s.entities:
            seen[e.id] = e
    return seen


def check_scene(seen: dict, robots: int) -> None:
    """What a user sees in the 3D panel: the arena, the wall (two boxes: one opening), the goal,
    every robot as a body with its heading and its id, and the planned places."""
    assert {"arena", "walls", "goal", "places", *(f"robot/{i}" for i in range(robots))} <= set(seen)
    assert len(seen["walls"].cubes) == 2 and len(seen["goal"].cubes) == 1
    for i in range(robots):
        body = seen[f"robot/{i}"]
        assert body.frame_id == "world" and len(body.cylinders) == 1 and len(body.arrows) == 1
        assert body.texts[0].text == str(i)
        assert 0 < body.cylinders[0].pose.position.x < 2.5 and 0 < body.cylinders[0].pose.position.y < 2.5
        assert abs(yaw_of(body.arrows[0].pose.orientation)) < 0.6  # testbed3's robots go +x
    assert len(seen["places"].spheres) == robots


@pytest.mark.slow
async def test_a_foxglove_client_sees_the_swarm_live():
    cfg = load_world("testbed3").model_copy(update={"time_limit_s": 3.0})  # 3 s of the run in real time
    live = LiveFoxglove(FoxgloveOptions(port=0))
    assert live.opts.host == "127.0.0.1"
    eyes = scripted_eyes(EyesChoice(), cfg.operator.fps) if importlib.util.find_spec("torch") else None
    async with FoxgloveClient(live.url) as client:
        await client.wait_for(lambda c: len(c.channels) >= 4, 10, "the server's first channels")
        assert client.ws.protocol == "foxglove.sdk.v1" and client.server_info["name"] == "hsi"
        summary = await run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), realtime=True,
                                       eyes=(lambda: eyes) if eyes else RunOptions.eyes, components=(live.run,)))
        await client.wait_for(lambda c: c.count("/hsi/robot/2/laser") >= 5, 10, "the scans of the last robot")
    advertised = {c["topic"]: c["schemaName"] for c in client.channels.values()}
    assert all(advertised.get(t) == s for t, s in SCHEMAS.items()), advertised
    assert {f"/hsi/robot/{i}/laser" for i in range(3)} <= set(advertised) and "/hsi/robot/3/laser" not in advertised
    scenes = [m for _, m in client.messages["/hsi/scene"]]
    check_scene(entities(scenes), 3)
    # 10 Hz: scenes over the run's wall time
    arrived = client.arrived["/hsi/scene"]
    rate = (len(arrived) - 1) / (arrived[-1] - arrived[0])
    assert 7.0 < rate < 11.0, rate
    scan = client.latest("/hsi/robot/0/laser")
    assert scan.frame_id == "robot_0" and len(scan.ranges) == 360 and any(math.isfinite(r) for r in scan.ranges)
    tf = client.latest("/hsi/tf")
    assert {t.child_frame_id for t in tf.transforms} == {"robot_0", "robot_1", "robot_2"}
    assert all(t.parent_frame_id == "world" for t in tf.transforms)
    logs = [m.message for _, m in client.messages["/hsi/log"]]
    assert sum(line.startswith("gesture Peace") for line in logs) == 1, logs  # once, though the operator repeats it
    assert any(line.startswith("command 0: Peace") for line in logs), logs
    if eyes is not None:  # what the operator's camera saw: the rendered hand and its silhouette
        image = client.latest("/hsi/operator/image")
        assert image.format == "jpeg" and image.data[:2] == b"\xff\xd8"
    assert summary["sim_time_s"] >= 2.9


@pytest.mark.slow
async def test_the_recording_carries_the_same_channels(tmp_path):
    cfg = load_world("testbed3")
    await run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), out=tmp_path, video=False))
    with (tmp_path / "run.mcap").open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        fox = {ch.topic: summary.schemas[ch.schema_id] for ch in summary.channels.values() if ch.message_encoding == "protobuf"}
        assert {t: s.name for t, s in fox.items() if t in SCHEMAS} == {t: s for t, s in SCHEMAS.items() if t != "/hsi/operator/image"}
        pool = descriptor_pool.DescriptorPool()
        names = set()
        for s in fox.values():
            for file in descriptor_pb2.FileDescriptorSet.FromString(s.data).file:
                if file.name not in names:
                    pool.Add(file)
                    names.add(file.name)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.SceneUpdate"))
        scenes = [cls.FromString(m.data) for _, ch, m in reader.iter_messages(topics=["/hsi/scene"])]
        counts = summary.statistics.channel_message_counts
        by_topic = {ch.topic: counts[cid] for cid, ch in summary.channels.items()}
    check_scene(entities(scenes), 3)
    sim_s = json.loads((tmp_path / "summary.json").read_text())["sim_time_s"]
    assert by_topic["/hsi/scene"] == pytest.approx(10 * sim_s, abs=2)  # 10 Hz of the run's clock
    assert by_topic["/hsi/world/status"] > 0 and by_topic["/hsi/robot/0/pose"] > 0  # today's channels, beside


def test_the_view_shows_chosen_scans_and_logs_each_event_once():
    keys = Keys()
    view = FoxgloveView(keys, scans=2)
    ranges = np.array([[1.0, 0.0], [2.0, 2.5], [3.0, 3.5]], "<f4")
    batch = ScanBatch(robot=[0, 1, 5], stamp=0.0, beams=2, ranges=ranges.tobytes())
    view.feed("scan_batch", keys.scan_batch, json.loads(batch.encode()))
    one = Scan(robot=7, stamp=0.0, ranges=np.ones(4, "<f4").tobytes())
    view.feed("scan", keys.scan(7), json.loads(one.encode()))  # not among the chosen robots
    view.feed("odom_batch", keys.odom_batch, {"robot": [0, 1, 5], "x": [1, 2, 3], "y": [0, 0, 0], "theta": [0, 1.0, 2.0]})
    for _ in range(2):  # the operator repeats its latest event
        view.feed("gesture", keys.gesture, {"gesture": "Palm", "stamp": 0.0, "seq": 0, "confidence": 1.0, "source": "op"})
    view.feed("state", keys.state(5), {"robot": 5, "interventions": 3, "target": [2.0, 1.0]})
    out = view.take(0.0)
    topics = [t for t, _ in out]
    assert topics.count("/hsi/log") == 2  # the gesture once, the safety line
    assert {"/hsi/robot/0/laser", "/hsi/robot/1/laser"} <= set(topics) and "/hsi/robot/5/laser" not in topics
    assert not any(t == "/hsi/robot/7/laser" for t in topics)
    laser0 = decoded(dict(out)["/hsi/robot/0/laser"])
    assert laser0.ranges[0] == 1.0 and math.isnan(laser0.ranges[1])  # 0.0 on our wire: no return, nothing drawn
    assert "3 commands changed" in decoded([m for t, m in out if t == "/hsi/log"][1]).message
    assert view.take(0.05) == [] and [t for t, _ in view.take(0.1)].count("/hsi/scene") == 1  # 10 Hz of the run's clock
    scene = decoded(dict(view.take(0.2))["/hsi/scene"])
    assert {e.id for e in scene.entities} == {"robot/0", "robot/1", "robot/5", "places"}


@pytest.mark.parametrize("robots", [3, 60, 1234])
def test_the_numpy_scene_is_the_message_the_sdk_makes(robots):
    from hsi.foxglove import scene as fx, wire

    rng = np.random.default_rng(robots)
    poses = {int(i): (float(rng.uniform(0, 50)), float(rng.uniform(0, 50)), float(rng.uniform(-3, 3)))
             for i in rng.permutation(robots)}
    places = {i: (float(rng.uniform(0, 5)), 1.5) for i in range(0, robots, 2)}
    reached = [bool(rng.integers(2)) for _ in range(robots)]
    world = fx.world_entities({"length": 50, "width": 50, "walls": [[1, 2, 3, 4]], "goal_x": 40.0}, 12.3)
    ids, rows = np.array(list(poses)), np.array(list(poses.values()))
    ours = decoded(wire.scene_update(12.3, ids, rows, 0.105, reached=reached, places_xy=places, world=world))
    sdk = decoded(fx.scene([*world, *fx.robot_entities(12.3, poses, 0.105, reached=reached, places=places)]))
    by_id = lambda m: sorted(m.entities, key=lambda e: e.id)  # noqa: E731 (the SDK's in dict order; ours labelled first)
    assert by_id(ours) == by_id(sdk)


def test_the_layouts_are_what_the_script_makes():
    spec = importlib.util.spec_from_file_location("foxglove_layout", REPO / "scripts" / "foxglove_layout.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for path, text in module.files().items():
        assert path.read_text() == text, f"{path} is stale: python scripts/foxglove_layout.py"
    fox = json.loads((REPO / "configs" / "foxglove" / "hsi.json").read_text())
    assert "/hsi/scene" in json.dumps(fox) and "/hsi/operator/image" in json.dumps(fox) and "/hsi/log" in json.dumps(fox)


def test_addresses_and_the_secure_refusal():
    assert foxglove_options("0").host == "127.0.0.1" and foxglove_options(":0").host == "127.0.0.1"
    assert foxglove_options("127.0.0.1:0").port == 0
    for bad in ("nowhere", "127.0.0.1:99999", "host:port"):
        with pytest.raises(ConfigError):
            foxglove_options(bad)
    with pytest.raises(ConfigError, match="--foxglove-insecure"):
        foxglove_component("0", SimpleNamespace(secure=Path("keys")))
    assert callable(foxglove_component("0", SimpleNamespace(secure=Path("keys")), insecure=True))


@pytest.mark.slow
def test_the_cli_refuses_a_bad_address_in_one_line():
    bad = subprocess.run([sys.executable, "-m", "hsi", "run", "--no-out", "--foxglove", "nowhere"], capture_output=True, text=True,
                         timeout=60, cwd=REPO)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "--foxglove" in bad.stderr, bad.stderr


@pytest.mark.slow
async def test_hsi_world_serves_the_swarm_live():
    """The deployment's simulator with --foxglove: its robots (none connected: they stand) and its
    map, to a client in this process."""
    import asyncio
    import re

    from hsi.transport.zenoh_bus import free_port
    from tests.processes import hsi_processes

    with hsi_processes() as start:
        world = start("world", "--world", "testbed3", "--wait", "1", "--listen", f"tcp/127.0.0.1:{free_port()}", "--foxglove", "0")
        line = await asyncio.wait_for(asyncio.to_thread(world.stdout.readline), 60)
        url = re.search(r"ws://127\.0\.0\.1:\d+", line)
        assert url is not None, line
        async with FoxgloveClient(url.group(0)) as client:
            await client.wait_for(lambda c: c.count("/hsi/scene") >= 12 and c.count("/hsi/robot/2/laser") >= 1, 60,
                                  "a second of scenes and the scans")
    seen = entities(m for _, m in client.messages["/hsi/scene"])
    assert {"arena", "walls", "goal", "robot/0", "robot/1", "robot/2"} <= set(seen)


def test_the_operators_picture_carries_the_landmarks_the_eyes_found():
    import cv2

    keys = Keys()
    view = FoxgloveView(keys)
    ok, jpeg = cv2.imencode(".jpg", np.zeros((240, 320, 3), np.uint8))
    hand = {"points": [(0.3 + 0.02 * (k % 5), 0.3 + 0.02 * (k // 5)) for k in range(21)],
            "box": [(0.2, 0.2), (0.6, 0.2), (0.6, 0.7), (0.2, 0.7)], "right": 0.9, "tracked": False}
    view.feed("eyes", keys.operator_eyes, {"hand": hand})
    view.feed("frame", keys.operator_frame, jpeg.tobytes())
    image = decoded(dict(view.take(0.0))["/hsi/operator/image"])
    seen = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_COLOR)
    assert image.format == "jpeg" and seen.shape == (240, 320, 3)
    assert (seen[..., 1] > 150).sum() > 50  # the green finger lines drawn over a black frame
