"""Onboard perception in the secure profile (issue 18): ``hsi run --perception onboard --secure
DIR`` with every component on its own role's certificate, through the hub's access control."""

import asyncio
import json

import pytest

from hsi.config import TransportConfig, load_world, with_perception
from hsi.console.recording import read_recording
from hsi.nodes.onboard import onboard_options
from hsi.nodes.run import RunOptions, run
from hsi.operator.plan import parse_plan
from tests.processes import hsi

pytestmark = pytest.mark.slow  # a whole run over mutual TLS


@pytest.fixture(scope="module")
def testbed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("onboard-keys") / "testbed"
    p = hsi("keys", "init", str(folder), "--robots", "3", timeout=60)
    assert p.returncode == 0, p.stderr
    return folder


def test_a_secure_onboard_run_agrees_and_the_hub_denies_nothing(testbed, tmp_path):
    """Every robot's votes, decisions, certificates and camera pass the hub; nothing the run does
    is denied; the world's recorder hears the decisions and the votes (its summary's sequences
    and message rates come from them), the console-role recorder writes them to run.mcap."""
    cfg = with_perception(load_world("testbed3"), "onboard")
    opts = RunOptions(world=cfg, transport=TransportConfig(kind="zenoh", secure=testbed), out=tmp_path, video=False,
                      onboard=onboard_options(cfg))
    s = asyncio.run(run(opts))
    planned = [g for step in parse_plan(cfg.plan) for g in step.gestures]
    assert s["secure"] and s["perception"] == "onboard"
    assert s["denied"]["total"] == 0, s["denied"]
    assert s["success"] and s["sequences_agree"], s
    assert s["applied_sequences"] == [{"robots": "0-2", "sequence": planned}]  # the world heard every robot's decisions
    assert s["agreement"]["messages_per_robot_per_s"] > 0  # ... and their votes
    topics = {r.topic for r in read_recording(tmp_path / "run.mcap")}
    for i in range(3):
        assert {f"/hsi/robot/{i}/vote", f"/hsi/robot/{i}/decision", f"/hsi/robot/{i}/camera"} <= topics
    assert "/hsi/operator/hand" in topics
