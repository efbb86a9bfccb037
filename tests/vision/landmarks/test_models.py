"""The shipped model files and what a missing, corrupt or wrong one gives: a one-line ValueError
naming the file."""

import json

import pytest

from hsi.vision.landmarks import HandLandmarker, load_landmarker
from hsi.vision.landmarks.models import DEFAULT_HAND, DEFAULT_PALM, HANDS_DIR
from hsi.vision.weights_path import sha256


def one_line_error(make, *words):
    with pytest.raises(ValueError) as e:
        make()
    msg = str(e.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_the_shipped_files_are_the_ones_the_manifest_describes():
    manifest = json.loads((HANDS_DIR / "manifest.json").read_text())
    for path in (DEFAULT_PALM, DEFAULT_HAND):
        entry = manifest["models"][path.stem]
        assert entry["sha256"] == sha256(path) and entry["bytes"] == path.stat().st_size
    assert sum(p.stat().st_size for p in HANDS_DIR.glob("*.onnx")) <= 10_000_000
    notice = (HANDS_DIR / "NOTICE").read_text()
    assert "Apache License" in notice and "MediaPipe" in notice and manifest["wheel_sha256"] in notice
    assert (HANDS_DIR / "LICENSE").read_text().lstrip().startswith("Apache License")


def test_the_default_models_load():
    lm = load_landmarker()
    assert isinstance(lm, HandLandmarker) and lm.tracking


def test_a_missing_model_file(tmp_path):
    missing = tmp_path / "palm.onnx"
    one_line_error(lambda: load_landmarker(palm_model=missing), str(missing), "not found")
    one_line_error(lambda: load_landmarker(hand_model=missing), str(missing), "not found")


def test_a_corrupt_model_file(tmp_path):
    corrupt = tmp_path / "hand.onnx"
    corrupt.write_bytes(DEFAULT_HAND.read_bytes()[:50_000])  # a truncated download
    one_line_error(lambda: load_landmarker(hand_model=corrupt), str(corrupt), "not a readable ONNX model")


def test_the_wrong_model_in_a_slot():
    one_line_error(lambda: load_landmarker(hand_model=DEFAULT_PALM), str(DEFAULT_PALM), "expected input")
    one_line_error(lambda: load_landmarker(palm_model=DEFAULT_HAND), str(DEFAULT_HAND), "expected input")
