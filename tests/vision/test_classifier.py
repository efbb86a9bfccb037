"""The shipped weights: they load, match their manifest, and name real and rendered gestures."""

import json

import numpy as np
import pytest

from hsi import GESTURES
from hsi.vision.render import render
from hsi.vision.weights import DEFAULT_WEIGHTS, sha256


def test_shipped_weights_are_small_and_match_the_manifest():
    manifest = json.loads((DEFAULT_WEIGHTS.parent / "manifest.json").read_text())
    assert DEFAULT_WEIGHTS.stat().st_size < 1_000_000
    assert manifest["weights"]["sha256"] == sha256(DEFAULT_WEIGHTS)
    assert manifest["labels"] == list(GESTURES)
    assert set(manifest["val_per_class_accuracy"]) >= set(GESTURES[:-1])


def test_predict_accepts_grey_and_bgr_of_any_size(classifier):
    for frame in (np.zeros((480, 640), np.uint8), np.zeros((100, 70, 3), np.uint8), np.zeros((576, 640, 1), np.uint8)):
        p = classifier.predict(frame)
        assert p.gesture in GESTURES and 0 <= p.confidence <= 1
        assert set(p.probs) == set(GESTURES) and sum(p.probs.values()) == pytest.approx(1, abs=1e-4)
        assert p.probs[p.gesture] == max(p.probs.values())


def test_empty_frames_are_none(classifier):
    rng = np.random.default_rng(0)
    black = np.zeros((480, 640, 3), np.uint8)
    noisy = np.clip(rng.normal(15, 20, (480, 640, 3)), 0, 255).astype(np.uint8)
    assert [p.gesture for p in classifier.predict_batch([black, noisy])] == ["None", "None"]


def test_held_out_real_silhouettes(classifier, data_dir):
    """Frames of blocks the model never trained on (the test blocks of the block split)."""
    from hsi.vision.training.evaluate import evaluate_heldout

    r = evaluate_heldout(classifier, data_dir, "test")
    assert r["n"] > 200 and not r["errors"]
    assert r["accuracy"] > 0.9
    assert all(v["recall"] > 0.75 for v in r["per_class"].values()), r["per_class"]


def test_rendered_gestures_are_named_correctly(classifier):
    rng = np.random.default_rng(2024)  # a seed training never used
    truth = [g for g in GESTURES for _ in range(15)]
    pred = [p.gesture for p in classifier.predict_batch([render(g, rng) for g in truth])]
    acc = np.mean([p == t for p, t in zip(pred, truth)])
    assert acc > 0.9, list(zip(truth, pred))


def test_batch_equals_single(classifier):
    rng = np.random.default_rng(5)
    frames = [render(g, rng) for g in ("Fist", "Palm", "L")]
    batch = classifier.predict_batch(frames)
    for f, b in zip(frames, batch):
        s = classifier.predict(f)
        assert s.gesture == b.gesture and s.confidence == pytest.approx(b.confidence, abs=1e-5)


def test_bad_weights_file_is_a_clear_error(tmp_path):
    from hsi.vision import GestureClassifier

    bad = tmp_path / "w.pt"
    bad.write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a readable weights file"):
        GestureClassifier.load(bad)
    with pytest.raises(ValueError, match="not found"):
        GestureClassifier.load(tmp_path / "missing.pt")
