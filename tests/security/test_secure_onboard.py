"""Onboard perception in the secure profile (issue 18): ``hsi run --perception onboard --secure
DIR`` with every component on its own role's certificate, through the hub's access control. The
smoke world (configs/worlds/smoke.toml): the wiring, not the paper's result."""

import json

import pytest

from hsi.config import load_world
from hsi.console.recording import read_recording
from hsi.operator.plan import parse_plan
from tests.processes import hsi

pytestmark = pytest.mark.slow  # a whole run over mutual TLS, as a user starts it


@pytest.mark.xdist_group("onboard-deployments")  # real time, every robot its own camera and eyes: one at a time
def test_a_secure_onboard_run_agrees_and_the_hub_denies_nothing(testbed, tmp_path):
    """Every robot's votes, decisions, certificates and camera pass the hub; nothing the run does
    is denied; the world's recorder hears the decisions and the votes (its summary's sequences
    and message rates come from them), the console-role recorder writes them to run.mcap."""
    p = hsi("run", "--world", "smoke", "--perception", "onboard", "--secure", str(testbed), "--out", str(tmp_path / "r"),
            "--no-video", "--json", timeout=300)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout.strip().splitlines()[-1])
    planned = [g for step in parse_plan(load_world("smoke").plan) for g in step.gestures]
    assert s["secure"] and s["perception"] == "onboard" and s["transport"] == "zenoh"
    assert s["denied"]["total"] == 0, s["denied"]
    assert s["success"] and s["sequences_agree"], s
    assert s["applied_sequences"] == [{"robots": "0-2", "sequence": planned}]  # the world heard every robot's decisions
    assert s["agreement"]["messages_per_robot_per_s"] > 0  # ... and their votes
    topics = {r.topic for r in read_recording(tmp_path / "r" / "run.mcap")}
    for i in range(3):
        assert {f"/hsi/robot/{i}/vote", f"/hsi/robot/{i}/decision", f"/hsi/robot/{i}/camera"} <= topics
    assert "/hsi/operator/hand" in topics


@pytest.mark.xdist_group("onboard-deployments")  # real time, every robot its own camera and eyes: one at a time
def test_an_onboard_deployment_of_secure_processes_succeeds_and_nothing_is_denied(testbed):
    """The same as five processes (the world runs the hub and the cameras; each robot its own
    agent and eyes; the operator shows the hand), each with its own certificate."""
    import zenoh

    from hsi.security.tls import client_config
    from hsi.transport.zenoh_bus import free_port
    from tests.processes import hsi_processes, status_when
    from tests.waiting import wait_for

    tb, onboard = str(testbed), ("--perception", "onboard")
    endpoint = f"tls/127.0.0.1:{free_port()}"
    with hsi_processes() as start:
        world = start("world", "--world", "smoke", "--listen", endpoint, "--secure", tb, "--json", *onboard)
        for i in range(3):
            start("robot", "--id", str(i), "--world", "smoke", "--connect", endpoint, "--secure", tb, *onboard)
        # the operator once the world's cameras run (the console role sees their frames): the
        # hand's opening Peace is said once and again a second later, when it is over; cameras
        # that came after its first word would never see it (a race of the deployment's start)
        status_when(lambda r: "world" in r["alive"], "--connect", endpoint, "--secure", tb, timeout_s=60)
        frames = []
        watcher = zenoh.open(client_config(testbed, "console", [endpoint]))
        try:
            watcher.declare_subscriber("hsi/robot/*/camera", lambda sample: frames.append(1))
            wait_for(lambda: frames, 120, "the world's simulated cameras")
        finally:
            watcher.close()
        start("operator", "--world", "smoke", "--connect", endpoint, "--secure", tb, *onboard)
        out, err = world.communicate(timeout=180)
    assert world.returncode == 0, err
    s = json.loads(out.strip().splitlines()[-1])
    planned = [g for step in parse_plan(load_world("smoke").plan) for g in step.gestures]
    assert s["success"] and s["perception"] == "onboard" and s["sequences_agree"], s
    assert s["applied_sequences"] == [{"robots": "0-2", "sequence": planned}]
    assert s["denied"]["total"] == 0, s["denied"]
