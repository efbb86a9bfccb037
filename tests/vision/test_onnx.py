"""The classifier on onnxruntime (`hsi export`, `OnnxGestureClassifier`): the same answers as
torch's on held-out real frames, no torch in the robot's process, clear errors on bad files.

Bounds, measured on every held-out frame by `scripts/bench_onnx.py` (2911 frames of three people):
- fp32: labels and commands equal torch's on every frame; the largest |probability difference|
  seen is 8e-7. The bound is 1e-4: fp32 rounding of this network's dot products (up to ~1000
  terms, logits up to ~20) can reach a few 1e-5 on a logit, about half that on a probability; and
  it is 100 times smaller than the smallest real change we know of (int8 rounding moves
  probabilities by 0.01..0.04), and 3000 times smaller than the reject rule's margin (0.3).
- int8 (static, QDQ), through `OnnxGestureClassifier`'s session (`SESSION_CONFIG`: on x86-64
  the U8U8 kernels, whose sums are exact on every x86 CPU; ARM's are exact anyway): 100 % of
  labels on kojak's and emojinator's held-out frames, 99.55 % on stes's (3 frames of 667, where
  torch itself is unsure), largest |probability difference| 0.039, the same on every kernel path
  measured (`bench_onnx.py --cpus`: AVX2 without VNNI, SSE4.2, the Raspberry Pi 4's and 5's
  ARM cores; docs/recognition.md). onnxruntime's default session on an AVX2 CPU without VNNI sums
  uint8 x int8 pairs in saturating 16 bits: 96.8 % of labels, 98.5 % of commands and 0.36 on
  these frames, which is why the classifier never uses it.
  Asked here, on whatever CPU runs the test: at least 98 % of labels and of commands, and no
  probability moved by 0.1 or more.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hsi import GESTURES
from hsi.sources import read_image

# the exported models and torch's answers (seconds: export, calibration, 600 frames), made once:
# one worker runs the module
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("onnx")]

ROOT = Path(__file__).resolve().parents[2]
FP32_BOUND = 1e-4
INT8_AGREE, INT8_BOUND = 0.98, 0.1


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The shipped weights exported to fp32 and int8 in a temporary folder."""
    from hsi.vision.onnx_export import export_onnx

    return export_onnx(None, tmp_path_factory.mktemp("onnx") / "g.onnx", int8=True)


@pytest.fixture(scope="module")
def heldout(data_dir):
    """About 600 held-out real frames: kojak's test blocks, every 10th of emojinator's held-out
    blocks and every 5th of stes's test files (frames no model or calibration saw)."""
    from hsi.vision.training.people import available_sets

    try:
        sets = available_sets(data_dir, names=("kojak", "emojinator", "stes"))
    except ValueError as e:
        pytest.fail(str(e), pytrace=False)
    step = {"kojak": 1, "emojinator": 10, "stes": 5}
    return [read_image(s.path) for ps in sets for s in ps.split.test[:: step[ps.name]]]


def _all(clf, frames):
    return [p for i in range(0, len(frames), 64) for p in clf.predict_batch(frames[i : i + 64])]


@pytest.fixture(scope="module")
def torch_predictions(classifier, heldout):
    return _all(classifier, heldout)


def _onnx(path):
    from hsi.vision.onnx_classifier import OnnxGestureClassifier

    return OnnxGestureClassifier.load(path)


def test_fp32_gives_torchs_answer_on_every_held_out_frame(exported, heldout, torch_predictions):
    assert len(heldout) > 500
    got = _all(_onnx(exported["fp32"]["path"]), heldout)
    assert [(p.raw, p.gesture, p.reason) for p in got] == [(p.raw, p.gesture, p.reason) for p in torch_predictions]
    worst = max(abs(g.probs[k] - t.probs[k]) for g, t in zip(got, torch_predictions) for k in GESTURES)
    assert worst < FP32_BOUND, worst
    assert exported["fp32"]["max_abs_logit_diff"] < 1e-3  # export_onnx's own check, on random masks


def test_int8_agrees_on_nearly_every_held_out_frame(exported, heldout, torch_predictions):
    got = _all(_onnx(exported["int8"]["path"]), heldout)
    labels = np.mean([g.raw == t.raw for g, t in zip(got, torch_predictions)])
    cmds = np.mean([g.gesture == t.gesture for g, t in zip(got, torch_predictions)])
    worst = max(abs(g.probs[k] - t.probs[k]) for g, t in zip(got, torch_predictions) for k in GESTURES)
    assert labels >= INT8_AGREE and cmds >= INT8_AGREE and worst < INT8_BOUND, (labels, cmds, worst)
    assert exported["int8"]["bytes"] < 0.5 * exported["fp32"]["bytes"]


def test_every_session_takes_the_exact_int8_kernels(exported):
    """The promise above holds on any x86-64 CPU only through this entry (ARM ignores it)."""
    for kind in ("fp32", "int8"):
        opts = _onnx(exported[kind]["path"]).session.get_session_options()
        assert opts.get_session_config_entry("session.x64quantprecision") == "1"


def test_the_file_carries_what_the_torch_weights_carry(exported, classifier):
    from hsi.vision.weights import DEFAULT_WEIGHTS, sha256

    for kind in ("fp32", "int8"):
        clf = _onnx(exported[kind]["path"])
        assert clf.input_size == classifier.input_size
        assert clf.preprocess_cfg == classifier.preprocess_cfg and clf.reject == classifier.reject
        assert json.loads(clf.metadata["labels"]) == list(GESTURES)
        assert clf.metadata["source_sha256"] == sha256(DEFAULT_WEIGHTS)
    assert _onnx(exported["int8"]["path"]).metadata["quantization"].startswith("int8 static")


def test_the_shipped_onnx_file_is_the_shipped_weights(classifier, heldout, torch_predictions):
    """weights/gesture_squeezenet.onnx (for a robot, which cannot export without torch) comes
    from weights/gesture_squeezenet.pt as it is now: re-export with `hsi export` after training."""
    from hsi.vision.weights import DEFAULT_WEIGHTS, sha256
    from hsi.vision.weights_path import DEFAULT_ONNX

    clf = _onnx(DEFAULT_ONNX)
    assert clf.metadata["source_sha256"] == sha256(DEFAULT_WEIGHTS), "stale: re-export with `hsi export`"
    got = _all(clf, heldout[::4])
    assert [p.gesture for p in got] == [p.gesture for p in torch_predictions[::4]]


def test_the_loader_and_the_eyes_pick_onnxruntime_for_an_onnx_file(exported, data_dir):
    from hsi.vision.classifier import GestureClassifier
    from hsi.vision.eyes import make_eyes
    from hsi.vision.loader import load_classifier
    from hsi.vision.onnx_classifier import OnnxGestureClassifier

    path = exported["fp32"]["path"]
    assert isinstance(load_classifier(path), OnnxGestureClassifier)
    assert isinstance(load_classifier(), GestureClassifier)
    # the same scripted hand on the same real frames: the same events from either runtime
    script = [("Fist", 1.0), ("None", 0.5), ("Palm", 1.0), ("Peace", 1.0), ("None", 0.5)]
    events = []
    for w in (None, path):
        eyes = make_eyes("frames", frames_dir=data_dir, weights=w, seed=3)
        t, got = 0.0, [(d.gesture, d.t) for d in eyes.see("None", 0.0)]  # the clock starts at 0
        for shown, hold in script:
            t += hold
            got += [(d.gesture, round(d.t, 3)) for d in eyes.see(shown, t)]
        events.append(got)
    assert events[0] == events[1] and [g for g, _ in events[0]] == ["Fist", "Palm", "Peace"], events


# A fresh interpreter where importing torch raises: the robot's side must never need it.
NO_TORCH = """
import sys

class NoTorch:
    def find_spec(self, name, path=None, target=None):
        if name == "torch" or name.startswith("torch."):
            raise ImportError("torch is blocked in this process")
        return None

sys.meta_path.insert(0, NoTorch())
import numpy as np
from hsi.sources import read_image
from hsi.vision.onnx_classifier import OnnxGestureClassifier
from hsi.vision.eyes import make_eyes

clf = OnnxGestureClassifier.load(sys.argv[1])
p = clf.predict(read_image(sys.argv[2]))
eyes = make_eyes("live", weights=sys.argv[1])
for i in range(10):
    eyes.see_frame(read_image(sys.argv[2]), i / 30)
assert type(eyes.classifier) is OnnxGestureClassifier
print(p.gesture, p.raw, round(p.confidence, 6), "torch" in sys.modules)
"""


def test_the_robot_side_runs_without_torch(exported, data_dir, classifier):
    from hsi.vision.dataset import list_samples

    frame = next(s.path for s in list_samples(data_dir) if s.label == "Peace")
    p = subprocess.run([sys.executable, "-c", NO_TORCH, exported["fp32"]["path"], str(frame)],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    gesture, raw, conf, torch_loaded = p.stdout.split()
    want = classifier.predict(read_image(frame))
    assert (gesture, raw, torch_loaded) == (want.gesture, want.raw, "False")
    assert float(conf) == pytest.approx(want.confidence, abs=FP32_BOUND)


def test_the_blocker_would_catch_a_torch_import(exported, data_dir):
    """The check above means something: the same blocker stops the torch classifier."""
    code = NO_TORCH.split("import numpy")[0] + "import hsi.vision.classifier\n"
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode != 0 and "torch is blocked" in p.stderr


def _one_line_error(fn, match: str) -> str:
    with pytest.raises(ValueError, match=match) as e:
        fn()
    assert "\n" not in str(e.value), str(e.value)
    return str(e.value)


def test_bad_files_are_one_line_errors(tmp_path, exported):
    import onnx

    from hsi.vision.loader import load_classifier
    from hsi.vision.onnx_classifier import OnnxGestureClassifier
    from hsi.vision.onnx_export import export_onnx, set_metadata

    _one_line_error(lambda: OnnxGestureClassifier.load(tmp_path / "missing.onnx"), "not found")
    _one_line_error(lambda: load_classifier(tmp_path / "missing.onnx"), "not found")
    garbage = tmp_path / "garbage.onnx"
    garbage.write_bytes(b"not a protobuf at all \x00\xff" * 10)
    _one_line_error(lambda: OnnxGestureClassifier.load(garbage), "not a readable ONNX model")
    foreign = tmp_path / "foreign.onnx"  # a valid ONNX model that is not ours
    foreign.write_bytes(Path(exported["fp32"]["path"]).read_bytes())
    set_metadata(foreign, {})
    assert onnx.load(str(foreign)).graph.node  # still a model onnxruntime opens
    _one_line_error(lambda: OnnxGestureClassifier.load(foreign), "not an hsi gesture ONNX model")
    set_metadata(foreign, dict(_onnx(exported["fp32"]["path"]).metadata) | {"labels": '["A", "B"]'})
    _one_line_error(lambda: OnnxGestureClassifier.load(foreign), "labels")
    bad_pt = tmp_path / "w.pt"
    bad_pt.write_bytes(b"garbage")
    _one_line_error(lambda: export_onnx(bad_pt, tmp_path / "out.onnx"), "not a readable weights file")


def test_export_command(tmp_path):
    """`hsi export` (the function hsi.cli registers): JSON on success, one line and exit 2 on a bad file."""
    import typer
    from typer.testing import CliRunner

    from hsi.vision.cli import export_cmd

    app = typer.Typer()
    app.command("export")(export_cmd)
    app.command("other")(lambda: None)  # two commands: typer then takes the name as a subcommand
    from hsi.vision.weights import DEFAULT_WEIGHTS

    runner = CliRunner()
    out = tmp_path / "cli.onnx"
    r = runner.invoke(app, ["export", "--out", str(out)])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["fp32"]["path"] == str(out) and out.is_file() and "int8" not in summary
    mine = tmp_path / "mine.pt"  # without --out: beside the weights, never over the shipped .onnx
    mine.write_bytes(DEFAULT_WEIGHTS.read_bytes())
    r = runner.invoke(app, ["export", "--weights", str(mine)])
    assert r.exit_code == 0 and json.loads(r.stdout)["fp32"]["path"] == str(tmp_path / "mine.onnx"), r.output
    r = runner.invoke(app, ["export", "--weights", str(tmp_path / "nope.pt"), "--out", str(out)])
    assert r.exit_code == 2 and r.stderr.startswith("error: weights file not found") and r.stderr.count("\n") == 1
