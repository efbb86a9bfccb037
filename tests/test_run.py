"""The whole loop in one process: worlds, plans, transports, negative controls, junk on the bus."""

import json

import pytest

from hsi.nodes.run import RunOptions, run
from hsi.clock import Clock
from hsi.config import TransportConfig, load_world, with_safety
from hsi.operator.plan import parse_plan
from hsi.transport import Bus, Keys


def planned_gestures(world):
    return [g for step in parse_plan(world.plan) for g in step.gestures]


@pytest.mark.parametrize("name", ["testbed1", "testbed2", "testbed3"])
async def test_each_testbed_succeeds_with_its_plan(name):
    world = load_world(name)
    s = await run(RunOptions(world=world, transport=TransportConfig(kind="memory")))
    assert s["success"], s
    assert s["reached"] == [True, True, True]
    assert s["collisions"] == 0 and s["min_clearance_m"] > 0
    assert s["gestures"] == planned_gestures(world)
    assert s["dropped_messages"] == {"invalid": 0, "overflow": 0}


async def test_testbed3_over_zenoh():
    s = await run(RunOptions(world=load_world("testbed3"), transport=TransportConfig(kind="zenoh")))
    assert s["success"], s
    assert s["gestures"] == planned_gestures(load_world("testbed3"))
    # the world's own odometry, each message once: nothing for the agents to refuse
    assert not any(s["refused_odometry"].values()) and not any(s["refused_odometry_by_operator"].values()), s


@pytest.mark.slow
@pytest.mark.parametrize("name", ["testbed3", "testbed2"])
async def test_negative_control_peace_alone_hits_the_wall(name):
    """The paper's negative control, without the safety filter (with it: tests/test_safety_runs.py)."""
    s = await run(RunOptions(world=with_safety(load_world(name, plan="0:Peace"), False), transport=TransportConfig(kind="memory")))
    assert not s["success"]
    assert s["collisions_by_kind"]["robot_wall"] >= 2  # both outer robots
    assert s["reached"][1]  # the middle robot goes through the opening
    assert s["min_clearance_m"] < 0.005


@pytest.mark.slow
async def test_one_cohesion_step_is_not_enough_for_testbed2():
    """(Without the safety filter, which would hold the outer robots off the wall.)"""
    s = await run(RunOptions(world=with_safety(load_world("testbed2", plan="0:Peace;1.2:Palm,Fist,C,Peace"), False),
                             transport=TransportConfig(kind="memory")))
    assert not s["success"] and s["collisions_by_kind"]["robot_wall"] >= 2


async def test_the_papers_constant_speed_controller_also_passes_testbed3():
    world = load_world("testbed3")
    world = world.model_copy(update={"robot": world.robot.model_copy(update={"slow_turns": False})})
    s = await run(RunOptions(world=world, transport=TransportConfig(kind="memory")))
    assert s["success"], s


async def test_memory_runs_with_one_seed_repeat_exactly(tmp_path):
    def opts(seed, out):
        return RunOptions(world=load_world("testbed3"), transport=TransportConfig(kind="memory"), seed=seed, out=out)

    a = await run(opts(7, tmp_path / "a"))
    b = await run(opts(7, tmp_path / "b"))
    c = await run(opts(8, tmp_path / "c"))
    for s in (a, b, c):
        s.pop("wall_time_s"), s.pop("out")
    assert a == b
    assert (tmp_path / "a" / "events.jsonl").read_text() == (tmp_path / "b" / "events.jsonl").read_text()
    assert (tmp_path / "a" / "events.jsonl").read_text() != (tmp_path / "c" / "events.jsonl").read_text()


async def junk_on_every_key(bus: Bus, keys: Keys, clock: Clock) -> None:
    """Publishes malformed payloads on every key of the key space, twice a second."""
    t = 0.0
    while True:
        t += 0.5
        await clock.sleep_until(t)
        for key in (keys.gesture, keys.odom(0), keys.odom(2), keys.cmd_vel(1), keys.state(0)):
            bus.put_bytes(key, b'{"robot": "zero", "gesture": 12}')
            bus.put_bytes(key, b"\xff\xfe not json")


async def test_malformed_payloads_on_every_key_are_dropped_and_counted():
    s = await run(RunOptions(world=load_world("testbed3"), transport=TransportConfig(kind="memory"),
                             components=(junk_on_every_key,)))
    assert s["success"], s
    ticks = int(s["sim_time_s"] / 0.5)
    # each key has one subscriber here (odom: its agent and the operator), each junk put is 2 payloads
    assert s["dropped_messages"]["invalid"] >= 2 * 5 * ticks
    assert s["gestures"] == planned_gestures(load_world("testbed3"))


async def test_outputs_are_written(tmp_path):
    s = await run(RunOptions(world=load_world("testbed3"), transport=TransportConfig(kind="memory"), out=tmp_path))
    import cv2

    img = cv2.imread(str(tmp_path / "trajectory.png"))
    assert img is not None and img.shape[0] > 300 and img.shape[1] > 300
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert [e["gesture"] for e in events if e["kind"] == "gesture"] == s["gestures"]
    assert any(e["kind"] == "state" and e["cause"] == "C" for e in events)
    assert json.loads((tmp_path / "summary.json").read_text())["success"] is True
    video = cv2.VideoCapture(str(tmp_path / "run.mp4"))  # one frame per odometry tick, the first at 0 s
    ticks = round(s["sim_time_s"] * load_world("testbed3").odom_rate) + 1
    assert video.isOpened() and video.get(cv2.CAP_PROP_FRAME_COUNT) == ticks
    ok, frame = video.read()
    assert ok and frame.shape[0] > 300


async def test_a_larger_field_swarm_keeps_its_spacing():
    s = await run(RunOptions(world=load_world("field", robots=12), transport=TransportConfig(kind="memory")))
    assert s["success"], s
    assert 0.05 < s["min_clearance_m"] < 0.3 - 0.21 + 0.01  # it did close to the minimum spacing (0.3 m)


async def test_half_a_second_of_delay_with_the_slow_network_profile():
    world = load_world("testbed3", robot="burger-slow-network")
    s = await run(RunOptions(world=world, transport=TransportConfig(kind="memory", delay_s=0.5)))
    assert s["success"], s
    assert s["gestures"] == planned_gestures(load_world("testbed3"))  # the whole plan, despite a 1 s-late operator


@pytest.mark.parametrize("seed", [2, 5])
async def test_lost_gestures_are_recovered_from_the_operators_log(seed):
    """(Without the safety filter: with seed 5 the C that came late through the log leaves robot 2
    aimed 2 cm past the opening's edge, and the filter holds it 4 cm off, where it waits: it
    limits the speed, it never steers. docs/safety.md, "Where the guarantee ends".)"""
    world = with_safety(load_world("testbed3"), False)
    s = await run(RunOptions(world=world, transport=TransportConfig(kind="memory", loss=0.3), seed=seed))
    received = s["lost_messages"] + s["delivered_messages"]  # (the recorder's few, on a loss-free bus, included)
    assert 0.2 < s["lost_messages"] / received < 0.35  # the network did lose about 30 %
    assert s["success"], s
    # through the wall with every robot in step (the last step may be cut short: the run ends
    # when all robots are past the goal line)
    assert s["gestures"][:5] == planned_gestures(load_world("testbed3"))[:5]


async def test_latency_compensation_keeps_the_burger_at_full_speed_under_delay():
    def world(predict):
        w = load_world("testbed3")
        return w.model_copy(update={"robot": w.robot.model_copy(update={"predict_latency": predict, "stale_odom_s": 2.0})})

    paper = await run(RunOptions(world=world(False), transport=TransportConfig(kind="memory", delay_s=0.5)))
    ours = await run(RunOptions(world=world(True), transport=TransportConfig(kind="memory", delay_s=0.5)))
    assert not paper["success"]  # the control: v0 = 0.15 m/s, kp = 4 oscillates in a 1 s loop
    assert ours["success"], ours
    assert ours["gestures"][:5] == planned_gestures(load_world("testbed3"))[:5]  # through the wall as planned


async def test_a_run_ends_once_the_recorder_holds_every_agents_current_state():
    """`hsi.nodes.run._states_recorded`: the condition the end of a zenoh run waits for (each
    agent's served state is the last one the recorder heard), and what it says when it is not."""
    from hsi.messages import Mode, RobotState
    from hsi.nodes.report import Recorder
    from hsi.nodes.run import _states_recorded
    from hsi.transport import Keys, MemoryHub

    keys, hub = Keys(), MemoryHub()
    now = {0: RobotState(robot=0, stamp=1.0, mode=Mode.MOVING, cohesion_step=1, spacing=0.3, waypoint=2, x=1, y=1)}
    agent, asker = hub.bus(), hub.bus()
    agent.serve(keys.state(0), lambda: now[0].encode())
    recorder = Recorder()
    recorder.states.append({"robot": 0, "mode": "stopped", "cohesion_step": 1, "spacing": 0.3})  # an older state
    assert not await _states_recorded(asker, keys, recorder, 1, timeout_s=0.2)  # the last change is not in
    recorder.states.append({"robot": 0, "mode": "moving", "cohesion_step": 1, "spacing": 0.3})
    assert await _states_recorded(asker, keys, recorder, 1, timeout_s=5.0)
    assert not await _states_recorded(asker, keys, recorder, 2, timeout_s=0.2)  # robot 1 never answered
