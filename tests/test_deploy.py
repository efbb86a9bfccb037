"""The decentralized deployment: world, three robot agents and the operator as five OS
processes over zenoh on 127.0.0.1, each started and cleaned up here, also when a test fails.
testbed3 where a test proves the paper's result across processes; the smoke world
(configs/worlds/smoke.toml: testbed3's robots, no wall, one cohesion step, a goal 0.5 m ahead)
where it proves the wiring."""

import contextlib
import json
import signal
import subprocess

import pytest

from hsi.config import load_world
from hsi.operator.plan import parse_plan
from hsi.transport.zenoh_bus import free_port
from tests.processes import hsi, hsi_processes, status_when
from tests.waiting import wait_for

pytestmark = pytest.mark.slow  # separate processes, whole runs: `pytest -m "not slow"` leaves them out


def planned(world: str) -> list[str]:
    """Every gesture of the world's own plan, in order."""
    return [g for step in parse_plan(load_world(world).plan) for g in step.gestures]


def world_summary(world: subprocess.Popen, timeout: float = 120) -> dict:
    out, err = world.communicate(timeout=timeout)
    assert world.returncode == 0, err
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.parametrize("name, wire", [("testbed3", []), ("smoke", ["--ros2"])], ids=["native", "ros2"])
def test_five_processes_run_the_world_to_success(name, wire):
    """Natively, the paper's testbed3 (its plan and its wall) across five processes. With --ros2
    (the smoke world: the wiring) the world plays ROS 2 TurtleBot3s (CDR Twist in on
    tb3_N/cmd_vel) and the overhead tracker (odometry on hsi/robot/N/odom); the agents command
    the tb3 keys."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with hsi_processes(grace_s=5.0) as start:
        world = start("world", "--world", name, "--listen", endpoint, "--json", *wire)
        robots = [start("robot", "--id", str(i), "--world", name, "--connect", endpoint, *wire) for i in range(3)]
        operator = start("operator", "--world", name, "--connect", endpoint)
        s = world_summary(world)
        assert s["success"], s
        assert s["gestures"] == planned(name)
        assert s["realtime"] and s["transport"] == "zenoh"
        assert {p["robot"] for p in s["presence"] if p["alive"]} == {0, 1, 2}
        # the others stop cleanly on SIGTERM
        for p in (*robots, operator):
            p.send_signal(signal.SIGTERM)
            assert p.wait(timeout=10) == 0


@pytest.mark.xdist_group("onboard-deployments")  # real time, every robot its own camera and eyes: one at a time
def test_onboard_perception_across_five_processes():
    """Every robot process its own eyes (the ONNX classifier, no torch) on its simulated camera
    (hsi world draws the hand the operator process shows), and the robots agree over zenoh
    (the smoke world: the wiring; whole onboard runs of the testbeds are tests/test_onboard_runs.py)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    onboard = ("--perception", "onboard")
    with hsi_processes(grace_s=5.0) as start:
        world = start("world", "--world", "smoke", "--listen", endpoint, "--json", *onboard)
        robots = [start("robot", "--id", str(i), "--world", "smoke", "--connect", endpoint, *onboard) for i in range(3)]
        operator = start("operator", "--world", "smoke", "--connect", endpoint, *onboard)
        s = world_summary(world, timeout=180)
        assert s["success"], s
        assert s["perception"] == "onboard" and s["sequences_agree"]
        assert s["applied_sequences"] == [{"robots": "0-2", "sequence": planned("smoke")}]
        for p in (*robots, operator):
            p.send_signal(signal.SIGTERM)
            assert p.wait(timeout=10) == 0


@contextlib.contextmanager
def robot_states(endpoint: str):
    """Every `RobotState` published on the hub at ``endpoint``, as it arrives (a zenoh client)."""
    import zenoh

    from hsi.messages import RobotState
    from hsi.transport.zenoh_bus import zenoh_config

    states: list[RobotState] = []
    # the hub is a process just started: it listens once it has imported
    wait_for(lambda: listening(endpoint), 15, f"a hub listening on {endpoint}")
    session = zenoh.open(zenoh_config("client", connect=[endpoint]))
    try:
        session.declare_subscriber("hsi/robot/*/state", lambda s: states.append(RobotState.model_validate_json(s.payload.to_bytes())))
        yield states
    finally:
        session.close()


def listening(endpoint: str) -> bool:
    import socket

    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    try:
        socket.create_connection((host, int(port)), timeout=0.2).close()
        return True
    except OSError:
        return False


def test_a_robot_agent_killed_mid_run_and_restarted_rejoins():
    """The smoke world (the wiring): robot 0 killed after its cohesion step, on its way to the
    goal; the others arrive and the world waits for it."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with hsi_processes(grace_s=5.0) as start:
        world = start("world", "--world", "smoke", "--listen", endpoint, "--json", "-v")
        wait_for(lambda: listening(endpoint), 30, "the hub listening")  # (0.8 s or more on a loaded machine)
        with robot_states(endpoint) as states:
            robots = [start("robot", "--id", str(i), "--world", "smoke", "--connect", endpoint) for i in range(3)]
            start("operator", "--world", "smoke", "--connect", endpoint)
            # past the first cohesion step: robot 0 has moved sideways and is on its way
            wait_for(lambda: any(st.robot == 0 and st.cohesion_step == 1 and st.mode == "moving" for st in states), 60,
                     "robot 0 moving after the first cohesion step")
            assert world.poll() is None
            robots[0].kill()
            robots[0].wait(timeout=5)
            before = len(states)
            again = start("robot", "--id", "0", "--world", "smoke", "--connect", endpoint)
            # the new agent replays the operator's log: it holds the others' mode and cohesion at once
            wait_for(lambda: any(st.robot == 0 for st in states[before:]), 30, "the restarted robot's state")
            first = next(st for st in states[before:] if st.robot == 0)
            assert (first.mode, first.cohesion_step, first.cause) == ("moving", 1, "joined")
        s = world_summary(world)
        assert s["success"], s
        ups = [p for p in s["presence"] if p["robot"] == 0]
        assert [p["alive"] for p in ups] == [True, False, True]
        again.send_signal(signal.SIGTERM)
        assert again.wait(timeout=10) == 0


def test_bad_endpoints_and_missing_hub_are_one_line_errors():
    p = hsi("robot", "--id", "0", "--connect", "nonsense", timeout=30)
    assert p.returncode == 2 and "bad zenoh endpoint" in p.stderr and "Traceback" not in p.stderr
    p = hsi("robot", "--id", "7", "--world", "testbed3", timeout=30)
    assert p.returncode == 2 and "out of range" in p.stderr


def test_status_reports_who_is_up():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with hsi_processes(grace_s=5.0) as start:
        world = start("world", "--world", "testbed3", "--listen", endpoint, "--wait", "60")
        start("robot", "--id", "0", "--world", "testbed3", "--connect", endpoint)
        start("robot", "--id", "2", "--world", "testbed3", "--connect", endpoint)
        # asked until both robots are up (and their states in) as they come, then judged
        report = status_when(lambda r: {"robot/0", "robot/2"} <= set(r["alive"]) and len(r["states"]) >= 2,
                             "--connect", endpoint, duration="1")
        assert report["alive"] == ["robot/0", "robot/2", "world"]
        assert sorted(report["states"]) == ["0", "2"]  # asked for: JSON keys
        assert {st["mode"] for st in report["states"].values()} == {"stopped"}  # waiting for Peace
        assert report["gestures"] == []  # no operator yet
        assert world.poll() is None  # still waiting for robot 1


def test_a_hub_alone_joins_robots_and_status():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with hsi_processes(grace_s=5.0) as start:
        hub = start("hub", "--listen", endpoint)
        start("robot", "--id", "1", "--world", "testbed3", "--connect", endpoint)
        report = status_when(lambda r: "robot/1" in r["alive"], "--connect", endpoint)
        assert report["alive"] == ["hub", "robot/1"]
        hub.send_signal(signal.SIGTERM)
        assert hub.wait(timeout=10) == 0
