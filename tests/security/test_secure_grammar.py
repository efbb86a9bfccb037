"""The secure profile's grammar check (issue 19): the operator serves the digest of the grammar
it commands with on ``hsi/grammar`` (only its certificate may), and a robot whose own grammar is
another holds still and says why; the others go on. The smoke world (configs/worlds/smoke.toml)
with a time limit of 30 s (about 10 s take the others to the goal): the run ends at it, robot 2
short of the goal."""

import json
from pathlib import Path

import pytest

from hsi.transport.zenoh_bus import free_port
from tests.processes import hsi_processes, status_when

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow  # five processes over mutual TLS


def test_a_robot_with_another_grammar_holds_still(testbed, tmp_path):
    tb = str(testbed)
    smoke = tmp_path / "smoke30.toml"
    text = (ROOT / "configs" / "worlds" / "smoke.toml").read_text()
    assert "time_limit_s = 60.0" in text
    smoke.write_text(text.replace("time_limit_s = 60.0", "time_limit_s = 30.0"))
    endpoint = f"tls/127.0.0.1:{free_port()}"
    with hsi_processes() as start:
        world = start("world", "--world", str(smoke), "--listen", endpoint, "--secure", tb, "--json", "--wait", "60")
        for i in range(3):  # robot 2 was given another grammar than the swarm's
            extra = ("--grammar", "extended") if i == 2 else ()
            start("robot", "--id", str(i), "--world", str(smoke), "--connect", endpoint, "--secure", tb, *extra)
        start("operator", "--world", str(smoke), "--connect", endpoint, "--secure", tb)
        report = status_when(lambda r: (r["states"].get("2") or {}).get("cause") == "grammar", "--connect", endpoint,
                             "--secure", tb, timeout_s=120)
        assert report["decided"]["robots"]["2"]["another_grammar"]  # hsi status flags it too
        out, err = world.communicate(timeout=240)
    assert world.returncode == 0, err
    s = json.loads(out.strip().splitlines()[-1])
    assert s["reached"] == [True, True, False]  # robots 0 and 1 went; robot 2 held still
    assert s["denied"]["total"] == 0, s["denied"]
