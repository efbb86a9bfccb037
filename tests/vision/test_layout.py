"""The import graph: run-time vision code never reaches the training package, and a robot agent
never reaches vision at all."""

import subprocess
import sys

RUNTIME = ["hsi.vision.preprocess", "hsi.vision.model", "hsi.vision.classifier", "hsi.vision.filter",
           "hsi.vision.eyes", "hsi.vision.sources", "hsi.vision.render", "hsi.vision.weights"]


def _loaded_after(imports: list[str]) -> set[str]:
    code = ";".join(f"import {m}" for m in imports) + ";import sys;print('\\n'.join(sorted(sys.modules)))"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return set(p.stdout.split())


def test_run_time_vision_does_not_import_training_code():
    loaded = _loaded_after(RUNTIME)
    assert "hsi.vision.classifier" in loaded  # the probe itself worked
    assert not {m for m in loaded if m.startswith("hsi.vision.training")}


def test_robot_agent_imports_no_vision():
    loaded = _loaded_after(["hsi.swarm.agent"])
    assert "hsi.swarm.agent" in loaded
    assert not {m for m in loaded if m.startswith("hsi.vision")}
    assert "torch" not in loaded
