"""run.mcap: read back with the mcap reader, checked against the run's own summary."""

import json

import pytest
from mcap.reader import make_reader

from hsi.config import TransportConfig, load_world, with_safety
from hsi.console.recording import read_recording, summarise_recording
from hsi.messages import GestureEvent
from hsi.nodes.run import RunOptions, run

pytestmark = pytest.mark.xdist_group("recording")  # its recorded run, made once: one worker runs the module


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    import asyncio

    out = tmp_path_factory.mktemp("run")
    # testbed2 with one cohesion step too few and no safety filter: collisions, so the counters are not all zero
    world = with_safety(load_world("testbed2", plan="0:Peace;1.2:Palm,Fist,C,Peace"), False).model_copy(update={"time_limit_s": 30.0})
    summary = asyncio.run(run(RunOptions(world=world, transport=TransportConfig(kind="memory"), out=out, video=False)))
    return out / "run.mcap", summary


def channels(path):
    with path.open("rb") as f:
        s = make_reader(f).get_summary()
    return {c.topic: (s.schemas[c.schema_id].name, s.schemas[c.schema_id].encoding, c.message_encoding)
            for c in s.channels.values()}, s.statistics


@pytest.mark.slow
def test_every_kind_of_message_has_a_channel_with_a_schema(recorded):
    path, summary = recorded
    found, _ = channels(path)
    for i in range(summary["robots"]):
        assert found[f"/hsi/robot/{i}/odom"] == ("Odom", "jsonschema", "json")
        assert found[f"/hsi/robot/{i}/cmd_vel"] == ("CmdVel", "jsonschema", "json")
        assert found[f"/hsi/robot/{i}/state"] == ("RobotState", "jsonschema", "json")
        assert found[f"/hsi/robot/{i}/pose"][0] == "foxglove.PoseInFrame"
        assert found[f"/hsi/robot/{i}/twist"] == ("geometry_msgs/msg/Twist", "ros2msg", "cdr")
    assert found["/hsi/gesture"][0] == "GestureEvent"
    assert found["/hsi/world/status"][0] == "WorldStatus"
    assert found["/hsi/alive"][0] == "Presence"
    assert found["/hsi/world/config"][0] == "hsi.WorldMap"


@pytest.mark.slow
def test_message_counts_match_the_run(recorded):
    path, summary = recorded
    counts = summarise_recording(path)["messages"]
    assert counts["odom"] == summary["ticks"] * summary["robots"]  # every robot, every tick
    assert counts["world_status"] == summary["ticks"]
    assert counts["state"] == summary["state_messages"]
    assert counts["presence"] >= summary["robots"] + 2  # world, operator, each robot came up


@pytest.mark.slow
def test_gestures_decoded_from_the_file_equal_the_summary(recorded):
    path, summary = recorded
    seen, gestures = set(), []
    for r in read_recording(path, topics={"/hsi/gesture"}):
        e = GestureEvent.model_validate_json(r.data)
        if (e.source, e.seq) not in seen:
            seen.add((e.source, e.seq))
            gestures.append(e.gesture)
    assert gestures == summary["gestures"]
    assert gestures == ["Peace", "Palm", "Fist", "C", "Peace"]  # the plan given above


@pytest.mark.slow
def test_the_summary_recomputed_from_the_recording(recorded):
    path, summary = recorded
    again = summarise_recording(path)
    for k in ("gestures", "reached", "collisions", "collisions_by_kind", "min_clearance_m", "robots", "success", "sim_time_s"):
        assert again[k] == summary[k], k
    assert again["ended"] is True
    assert summary["collisions"] > 0  # one cohesion step too few: the outer robots touch the wall
    assert again["interventions"] == summary["safety"]["interventions"] == 0  # (no filter)


@pytest.mark.slow
def test_the_safety_filters_interventions_are_in_the_recording(tmp_path):
    import asyncio

    world = load_world("testbed3", plan="0:Peace").model_copy(update={"time_limit_s": 20.0})  # the filter holds them off the wall
    summary = asyncio.run(run(RunOptions(world=world, transport=TransportConfig(kind="memory"), out=tmp_path, video=False)))
    again = summarise_recording(tmp_path / "run.mcap")
    assert summary["collisions"] == again["collisions"] == 0
    assert again["interventions"] == summary["safety"]["interventions"] > 0
    assert again["messages"]["scan"] > 0  # every robot's laser scans, recorded


@pytest.mark.slow
def test_log_times_are_the_runs_simulated_clock(recorded):
    path, summary = recorded
    odom = read_recording(path, topics={"/hsi/robot/0/odom"})
    stamps = [json.loads(r.data)["stamp"] for r in odom]
    assert [round(r.t, 6) for r in odom] == [round(s, 6) for s in stamps]
    assert odom[0].t == 0.0 and abs(odom[-1].t - summary["sim_time_s"]) < 0.11


@pytest.mark.slow
def test_poses_are_foxglove_poses_of_the_odometry(recorded):
    path, _ = recorded
    odom = read_recording(path, topics={"/hsi/robot/1/odom"})
    poses = read_recording(path, topics={"/hsi/robot/1/pose"})
    assert len(poses) == len(odom)
    o, p = json.loads(odom[-1].data), json.loads(poses[-1].data)
    assert p["frame_id"] == "world"
    assert p["pose"]["position"]["x"] == pytest.approx(o["x"]) and p["pose"]["position"]["y"] == pytest.approx(o["y"])
    q = p["pose"]["orientation"]
    import math
    assert 2 * math.atan2(q["z"], q["w"]) == pytest.approx(o["theta"], abs=1e-9)


def test_a_file_that_is_no_recording_is_a_one_line_error(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(ValueError) as e:
        read_recording(bad)
    assert "\n" not in str(e.value)


@pytest.mark.slow
def test_commands_are_also_ros2_twists_that_a_cdr_reader_decodes(recorded):
    path, _ = recorded
    typesys = pytest.importorskip("rosbags.typesys", reason="the ros2 extra (rosbags) decodes CDR")
    Stores, get_typestore = typesys.Stores, typesys.get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    cmds = read_recording(path, topics={"/hsi/robot/2/cmd_vel"})
    twists = read_recording(path, topics={"/hsi/robot/2/twist"})
    assert len(twists) == len(cmds) > 0
    moving = next(i for i, c in enumerate(cmds) if json.loads(c.data)["v"] > 0)
    c, t = json.loads(cmds[moving].data), store.deserialize_cdr(twists[moving].data, "geometry_msgs/msg/Twist")
    assert (t.linear.x, t.angular.z) == (pytest.approx(c["v"]), pytest.approx(c["omega"]))
    assert twists[moving].t == cmds[moving].t
