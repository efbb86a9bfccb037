"""`hsi console --record` beside an onboard deployment (issue 18): world (the simulated cameras),
three robots (their own ONNX eyes), the operator (the hand), over zenoh on 127.0.0.1. The
console shows every robot's perception and camera; its recording says what the swarm agreed."""

import json
import re
import signal
import urllib.request

import pytest

from hsi.console.recording import summarise_recording
from hsi.transport.zenoh_bus import free_port
from tests.processes import hsi_processes
from tests.waiting import wait_for

pytestmark = pytest.mark.slow  # separate processes, a whole run


@pytest.mark.xdist_group("onboard-deployments")  # real time, every robot its own camera and eyes: one at a time
def test_the_console_shows_and_records_what_each_robot_saw_and_decided(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    record = tmp_path / "live.mcap"
    onboard = ("--perception", "onboard")
    with hsi_processes(merged=True) as start:
        world = start("world", "--world", "smoke", "--listen", endpoint, "--json", *onboard)
        console = start("console", "--connect", endpoint, "--console-listen", "127.0.0.1:0", "--record", str(record))
        url = wait_for(lambda: next((m.group(1) for line in console.lines
                                     if (m := re.match(r"console: (http://\S+)", line))), None), 30, "the console's URL")

        def state():
            with urllib.request.urlopen(url + "api/state", timeout=5) as r:
                return json.load(r)
        for i in range(3):
            start("robot", "--id", str(i), "--world", "smoke", "--connect", endpoint, *onboard)
        # the operator once the world's cameras run (the console shows their frames): the hand's
        # opening Peace is said once and again a second later, when it is over; cameras that came
        # after its first word would never see it (a race of the deployment's start)
        wait_for(lambda: state()["cameras"]["robots"], 120, "the world's simulated cameras on the console")
        start("operator", "--world", "smoke", "--connect", endpoint, *onboard)

        seen = wait_for(lambda: (s := state())["perception"] == "onboard" and len(s["robots"]) == 3
                        and all((r["perception"]["decided"] or 0) >= 2 for r in s["robots"]) and s, 90,
                        "three onboard robots that applied Peace and Palm, on the console")
        assert seen["cameras"]["robots"] == [0, 1, 2] and seen["cameras"]["thumbnails"]
        assert seen["console"]["camera_frames_heard"] > 0
        for r in seen["robots"]:
            assert r["perception"]["mode"] == "onboard" and r["perception"]["last"]["perception"] == "onboard"
        world.wait(timeout=120)
        assert world.returncode == 0, "".join(world.lines)
        summary = json.loads(world.lines[-1])
        wait_for(lambda: (st := state()["status"]) and st["final"], 30, "the world's last status on the console")
        end = state()
        assert end["sequences"]["agree"] and end["sequences"]["odd"] == []
        assert {r["perception"]["decided"] for r in end["robots"]} == {len(summary["applied_sequences"][0]["sequence"])}
        console.send_signal(signal.SIGTERM)
        assert console.wait(timeout=15) == 0, "".join(console.lines)
    again = summarise_recording(record)
    assert again["perception"] == "onboard" and again["sequences_agree"]
    assert again["applied_sequences"] == summary["applied_sequences"]
    assert again["messages"]["vote"] > 0 and again["messages"]["camera"] > 0 and again["messages"]["hand"] > 0
