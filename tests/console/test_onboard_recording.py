"""run.mcap of an onboard run (issue 18): the votes, the decisions, the hand and (bounded) the
robots' camera frames are in it; `summarise_recording` (``hsi replay``) says what the swarm
agreed; a replay shows each robot's perception and view."""

import asyncio
import base64
import json

import pytest

from hsi.clock import WallClock
from hsi.config import TransportConfig, load_world, with_perception
from hsi.console.recording import CAMERA_HZ, CAMERAS, McapRecorder, read_recording, summarise_recording
from hsi.console.replay import feed
from hsi.console.server import Console, ConsoleOptions
from hsi.messages import CameraFrame, Decision, Gossip
from hsi.nodes.onboard import onboard_options
from hsi.nodes.run import RunOptions, run
from hsi.operator.plan import parse_plan
from hsi.transport import Keys, local_network
from tests.waiting import stopped, until

pytestmark = pytest.mark.xdist_group("onboard-recording")  # its onboard run, made once: one worker runs the module

K = Keys()


@pytest.fixture(scope="module")
def onboard(tmp_path_factory):
    """testbed3, onboard perception, one faulty robot (a camera stuck on Fist), memory transport."""
    out = tmp_path_factory.mktemp("onboard")
    cfg = with_perception(load_world("testbed3"), "onboard")
    summary = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), out=out, video=False,
                                         onboard=onboard_options(cfg, faulty=1))))
    planned = [g for step in parse_plan(cfg.plan) for g in step.gestures]
    return out / "run.mcap", summary, planned


@pytest.mark.slow
def test_the_recording_says_what_the_swarm_agreed(onboard):
    path, summary, planned = onboard
    s = summarise_recording(path)
    assert s["perception"] == "onboard"
    assert s["sequences_agree"] is True
    assert s["applied_sequences"] == [{"robots": "0-2", "sequence": planned}]  # every robot applied the plan
    assert s["applied_sequences"] == summary["applied_sequences"]  # what the run's own summary says
    assert s["gestures"] == planned and s["gesture_events"] == 0  # nobody recognised for the swarm
    assert s["messages"]["decision"] == 3 * len(planned)  # one Decision per command and robot
    assert s["messages"]["vote"] > 0 and s["messages"]["hand"] > 0
    assert s["success"] == summary["success"] is True


@pytest.mark.slow
def test_votes_and_decisions_are_recorded_as_they_were_sent(onboard):
    path, summary, planned = onboard
    decisions = [Decision.model_validate_json(r.data) for r in read_recording(path, topics={"/hsi/robot/2/decision"})]
    assert [d.gesture for d in sorted(decisions, key=lambda d: d.height)] == planned
    assert all(d.perception == "onboard" and d.robot == 2 for d in decisions)
    votes = [Gossip.model_validate_json(r.data) for r in read_recording(path, topics={f"/hsi/robot/{i}/vote" for i in range(3)})]
    faulty = int(next(iter(summary["agreement"]["faulty"])))
    own = {(g.robot, v.gesture) for g in votes for v in g.votes if v.kind == "obs" and v.robot == g.robot}
    assert (faulty, "Fist") in own  # the stuck camera's sightings, signed by its robot
    assert all(abs(r.t - json.loads(r.data)["stamp"]) < 1e-6 for r in read_recording(path, topics={"/hsi/robot/0/vote"}))  # (ns)


@pytest.mark.slow
def test_camera_frames_are_recorded_at_most_CAMERA_HZ_per_robot_and_shown_to_foxglove(onboard):
    path, summary, _ = onboard
    for i in range(3):
        frames = read_recording(path, topics={f"/hsi/robot/{i}/camera"})
        stamps = [CameraFrame.model_validate_json(r.data).stamp for r in frames]
        gaps = [b - a for a, b in zip(stamps, stamps[1:])]
        assert min(gaps) >= 1.0 / CAMERA_HZ - 1e-6  # never more often than CAMERA_HZ
        # ... and not much less often: the cameras run at 15 Hz from the robots' first odometry on
        assert len(frames) >= 0.9 * CAMERA_HZ * summary["sim_time_s"], (i, len(frames))
        visible = [r for r in frames if CameraFrame.model_validate_json(r.data).jpeg]
        images = read_recording(path, topics={f"/hsi/robot/{i}/image"})
        assert len(images) == len(visible) > 0  # every frame with the hand in sight, as a Foxglove image
        img = json.loads(images[0].data)
        assert img["format"] == "jpeg" and base64.b64decode(img["data"], validate=True)[:2] == b"\xff\xd8"
        assert base64.b64decode(img["data"]) == CameraFrame.model_validate_json(visible[0].data).jpeg


async def test_the_recorder_keeps_only_the_first_robots_cameras(tmp_path):
    """A camera beyond robot CAMERAS-1 is not recorded at all; one within is thinned to CAMERA_HZ."""
    async with local_network(TransportConfig(kind="memory")) as open_bus:
        rec = McapRecorder(tmp_path / "r.mcap")
        task = asyncio.create_task(rec.run(open_bus(), K, WallClock()))
        bus = open_bus()
        await asyncio.sleep(0)  # the recorder subscribes
        for k in range(30):  # 2 s of a 15 Hz camera, two robots
            for robot in (0, CAMERAS):
                bus.put(K.camera(robot), CameraFrame(robot=robot, stamp=k / 15, width=160, height=120, jpeg=b"\xff\xd8\xff"))
        await until(lambda: rec.counts[f"/hsi/robot/0/camera"] >= 10, 10, "robot 0's frames written")
        await stopped(task)
    topics = {r.topic for r in read_recording(tmp_path / "r.mcap")}
    assert f"/hsi/robot/{CAMERAS}/camera" not in topics and f"/hsi/robot/{CAMERAS}/image" not in topics
    stamps = [round(r.t, 6) for r in read_recording(tmp_path / "r.mcap", topics={"/hsi/robot/0/camera"})]
    assert stamps == [round(k / 5, 6) for k in range(10)]  # every third frame of 15 Hz: 5 Hz


@pytest.mark.slow
def test_a_replay_shows_each_robots_perception_and_its_camera(onboard):
    path, summary, planned = onboard
    console = Console(ConsoleOptions(port=0), K)
    feed(console, read_recording(path))
    snap = console.view.snapshot()
    assert snap["perception"] == "onboard" and snap["sequences"]["agree"] and snap["sequences"]["odd"] == []
    faulty = int(next(iter(summary["agreement"]["faulty"])))
    for r in snap["robots"]:
        p = r["perception"]
        assert p["decided"] == len(planned) and p["last"]["gesture"] == planned[-1]
        assert p["faulty"] == ("stuck" if r["id"] == faulty else "")
        assert not r["perception_odd"]
    assert sorted(console.cameras) == [0, 1, 2]  # each robot's newest frame, for the page
