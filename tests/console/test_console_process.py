"""`hsi console --record` as one more process beside the five of the deployment (the operator with
its own `--console`), over zenoh on 127.0.0.1: it sees the swarm, and its recording holds the
run's gestures and the world's totals. The smoke world (configs/worlds/smoke.toml): the wiring."""

import json
import re
import signal
import urllib.request

from hsi.config import load_world
from hsi.console.recording import summarise_recording
from hsi.transport.zenoh_bus import free_port
from tests.processes import hsi_processes
from tests.waiting import wait_for
import pytest

pytestmark = pytest.mark.slow  # separate processes, whole runs: `pytest -m "not slow"` leaves them out


def test_the_console_beside_the_deployment_sees_and_records_the_run(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    record = tmp_path / "live.mcap"
    with hsi_processes(merged=True) as start:
        world = start("world", "--world", "smoke", "--listen", endpoint, "--json")
        console = start("console", "--connect", endpoint, "--console-listen", "127.0.0.1:0", "--record", str(record))
        url = wait_for(lambda: next((m.group(1) for line in console.lines
                                     if (m := re.match(r"console: (http://\S+)", line))), None), 30, "the console's URL")
        for i in range(3):
            start("robot", "--id", str(i), "--world", "smoke", "--connect", endpoint)
        operator = start("operator", "--world", "smoke", "--connect", endpoint, "--console", "--console-listen", "127.0.0.1:0")
        op_url = wait_for(lambda: next((m.group(1) for line in operator.lines
                                        if (m := re.match(r"console: (http://\S+)", line))), None), 30, "the operator's console")

        def state():
            with urllib.request.urlopen(url + "api/state", timeout=5) as r:
                return json.load(r)

        seen = wait_for(lambda: (s := state())["map"] and len([r for r in s["robots"] if r["pose"]]) == 3 and s, 60,
                        "three robots and the map on the console")
        assert seen["map"]["name"] == "smoke" and seen["map"]["goal_x"] == load_world("smoke").swarm.goal_x
        assert {"world", "robot/0", "robot/1", "robot/2"} <= {k for k, up in seen["presence"].items() if up}
        # `hsi operator --console`: its own console, and the operator shows it what its (label) eyes see
        with urllib.request.urlopen(op_url + "api/state", timeout=5) as r:
            assert json.load(r)["live"] is True
        eyes = wait_for(lambda: state()["eyes"], 30, "the operator's eyes on the console")
        assert eyes["probs"] == {} and eyes["needed"] >= 1  # label eyes: no probabilities
        world.wait(timeout=120)
        assert world.returncode == 0, "".join(world.lines)
        summary = json.loads(world.lines[-1])
        wait_for(lambda: (st := state()["status"]) and st["final"], 30, "the world's last status on the console")
        console.send_signal(signal.SIGTERM)
        assert console.wait(timeout=15) == 0, "".join(console.lines)
        assert any("wrote" in line for line in console.lines)
        again = summarise_recording(record)
        assert again["gestures"] == summary["gestures"]
        assert again["reached"] == summary["reached"] and again["collisions"] == summary["collisions"]
        assert again["min_clearance_m"] == summary["min_clearance_m"] and again["ended"]
        assert again["messages"]["odom"] > 0 and again["robots"] == 3
