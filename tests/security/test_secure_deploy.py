"""The secure profile as users start it: separate OS processes over mutual TLS on 127.0.0.1,
with keys made by ``hsi keys`` in a temporary folder."""

import asyncio
import json
import signal
import time

import pytest

from hsi.config import load_world
from hsi.messages import CmdVel, GestureEvent, Odom
from hsi.operator.plan import parse_plan
from hsi.security.tls import client_config
from hsi.transport.keys import Keys
from hsi.transport.zenoh_bus import ZenohBus, free_port
from tests.processes import hsi, hsi_processes, status_when
from tests.waiting import until

pytestmark = pytest.mark.slow  # separate processes, whole runs: `pytest -m "not slow"` leaves them out

K = Keys()


@pytest.fixture
def processes():
    with hsi_processes() as start:
        yield start


def test_five_secure_processes_run_the_world_and_nothing_is_denied(key_folders, processes):
    """The smoke world (configs/worlds/smoke.toml): the secure wiring, not the paper's result."""
    tb = str(key_folders[0])
    endpoint = f"tls/127.0.0.1:{free_port()}"
    world = processes("world", "--world", "smoke", "--listen", endpoint, "--secure", tb, "--json")
    robots = [processes("robot", "--id", str(i), "--world", "smoke", "--connect", endpoint, "--secure", tb) for i in range(3)]
    operator = processes("operator", "--world", "smoke", "--connect", endpoint, "--secure", tb)
    everyone = {"hub", "world", "operator", "robot/0", "robot/1", "robot/2"}
    # (and the hub's count of denials in: on a loaded machine its answer can miss one status's second)
    report = status_when(lambda r: everyone <= set(r["alive"]) and r["denied"] is not None, "--connect", endpoint, "--secure", tb,
                         duration="1")
    out, err = world.communicate(timeout=120)
    assert world.returncode == 0, err
    s = json.loads(out.strip().splitlines()[-1])
    assert s["success"], s
    assert s["gestures"] == [g for step in parse_plan(load_world("smoke").plan) for g in step.gestures]
    assert s["denied"]["total"] == 0, s["denied"]  # the profile allows all the system needs
    assert report["denied"]["total"] == 0
    for p in (*robots, operator):
        p.send_signal(signal.SIGTERM)
        assert p.wait(timeout=10) == 0


def test_hsi_run_secure_gives_each_component_its_own_role(key_folders, tmp_path):
    """Also its recorder of everything (run.mcap), which reads as the console."""
    p = hsi("run", "--world", "smoke", "--secure", str(key_folders[0]), "--eyes", "label", "--out", str(tmp_path / "r"), "--no-video", "--json", timeout=120)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout.strip().splitlines()[-1])
    assert s["success"] and s["secure"] and s["denied"]["total"] == 0, s
    assert (tmp_path / "r" / "run.mcap").stat().st_size > 1000


async def test_status_shows_what_the_hub_denied_by_role(key_folders, processes):
    tb = key_folders[0]
    endpoint = f"tls/127.0.0.1:{free_port()}"
    hub = processes("hub", "--listen", endpoint, "--secure", str(tb))
    assert hub.stdout.readline().startswith("hub: listening")
    robot1 = console = None

    def connected():
        try:
            return ZenohBus(client_config(tb, "robot-1", [endpoint]))
        except ConnectionError:  # its TLS listener is not accepting yet
            return None

    robot1 = await until(connected, 10, f"the secure hub on {endpoint} to accept robot-1", poll_s=0.05)
    console = ZenohBus(client_config(tb, "console", [endpoint]))  # a subscriber robot-1 may know of
    heard = console.subscribe({"hsi/**": lambda key, payload: payload})
    try:
        async with asyncio.timeout(10):  # robot-1 knows of the console's subscription once its own cmd_vel is heard
            while heard.get_nowait() is None:
                robot1.put(K.cmd_vel(1), CmdVel(robot=1, stamp=0, v=0.0, omega=0.0))  # allowed: not counted
                await asyncio.sleep(0.05)
        for i in range(4):
            robot1.put(K.gesture, GestureEvent(gesture="Peace", stamp=i, seq=i))
            robot1.put(K.cmd_vel(0), CmdVel(robot=0, stamp=i, v=0.2, omega=0.0))
            robot1.put(K.odom(0), Odom(robot=0, stamp=i, x=1.0, y=1.0, theta=0.0))
    finally:
        await robot1.close()
        await console.close()
    line = []
    for _ in range(10):  # the hub counts from its router's log, a moment later: ask until the count is in
        p = await asyncio.to_thread(hsi, "status", "--connect", endpoint, "--secure", str(tb), "--duration", "0.5")
        assert p.returncode == 0, p.stderr
        line = [x for x in p.stdout.splitlines() if x.startswith("hub denied")]
        if line and line[0].startswith("hub denied 12 "):
            break
    assert line and line[0].startswith("hub denied 12 attempts (robot-1 12)"), p.stdout
    assert "up: hub" in p.stdout


def test_without_a_certificate_or_with_another_authority_a_process_stops_with_one_line(key_folders, processes, tmp_path):
    tb, outsider = key_folders
    endpoint = f"tls/127.0.0.1:{free_port()}"
    hub = processes("hub", "--listen", endpoint, "--secure", str(tb))
    assert hub.stdout.readline().startswith("hub: listening")
    empty = tmp_path / "empty"
    empty.mkdir()
    cases = [
        (["robot", "--id", "1", "--secure", str(empty), "--connect", endpoint], "no certificate"),
        (["status", "--secure", str(outsider), "--connect", endpoint], "the hub's certificate does not verify"),
        (["robot", "--id", "1", "--secure", str(outsider), "--connect", endpoint], "another testbed"),
        (["robot", "--id", "1", "--secure", str(tb), "--connect", endpoint.replace("tls/", "tcp/")], "needs tls/ endpoints"),
        (["robot", "--id", "1", "--secure", str(tb), "--mode", "peer"], "needs client mode"),
    ]
    for args, message in cases:
        started = time.monotonic()
        p = hsi(*args, timeout=40)
        assert p.returncode == 2, (args, p.stdout, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr and message in p.stderr, (args, p.stderr)
        assert time.monotonic() - started < 20, args  # not the 30 s of waiting for a hub that is not up


def test_a_plain_tcp_client_cannot_reach_a_secure_hub(key_folders, processes):
    endpoint = f"tls/127.0.0.1:{free_port()}"
    hub = processes("hub", "--listen", endpoint, "--secure", str(key_folders[0]))
    assert hub.stdout.readline().startswith("hub: listening")
    p = hsi("status", "--connect", endpoint.replace("tls/", "tcp/"), "--duration", "0.5")
    assert p.returncode == 2 and "cannot connect to tcp/127.0.0.1:" in p.stderr and ".rs:" not in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_hsi_console_secure_joins_as_the_console_role(key_folders, processes):
    tb = str(key_folders[0])
    endpoint = f"tls/127.0.0.1:{free_port()}"
    hub = processes("hub", "--listen", endpoint, "--secure", tb)
    assert hub.stdout.readline().startswith("hub: listening")
    console = processes("console", "--connect", endpoint, "--secure", tb, "--console-listen", "127.0.0.1:0")
    assert console.stdout.readline().startswith("console: http://127.0.0.1:")
    report = status_when(lambda r: "console" in r["alive"], "--connect", endpoint, "--secure", tb, timeout_s=30)
    assert report["denied"]["total"] == 0, report
