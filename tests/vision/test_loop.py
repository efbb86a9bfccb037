"""The classifier in the loop: every testbed driven by vision eyes instead of labels, through
the CLI as a user runs it (rendered frames, and the real silhouettes with --frames)."""

import json
import subprocess
import sys

import pytest

from hsi.config import load_world
from hsi.operator.plan import parse_plan


@pytest.mark.parametrize("world", ["testbed1", "testbed2", "testbed3"])
@pytest.mark.parametrize("kind", ["render", "frames"])
def test_each_testbed_succeeds_with_the_classifier_in_the_loop(world, kind, data_dir):
    extra = ["--frames", str(data_dir)] if kind == "frames" else []
    p = subprocess.run([sys.executable, "-m", "hsi", "run", "--world", world, "--transport", "memory", "--no-out",
                        "--json", *extra], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout.strip().splitlines()[-1])
    assert s["success"] is True, s
    planned = [g for step in parse_plan(load_world(world).plan) for g in step.gestures]
    assert s["gestures"] == planned  # the filter emitted exactly the planned gestures, no more, no fewer
    assert s["operator"].startswith("scripted, " + ("real frames" if kind == "frames" else "rendered"))
