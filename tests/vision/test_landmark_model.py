"""The landmark gesture model's file and reject rule, without the landmarker: the rule's table
row by row, a file written and read back, and bad files refused in one line."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from hsi import GESTURES
from hsi.vision.landmarks.features import N_FEATURES
from hsi.vision.landmarks.gesture_model import (FORMAT, GestureModel, LandmarkRejectConfig, predictions,
                                                reject_codes, REASONS)

RULE = LandmarkRejectConfig(min_presence=0.6, min_confidence=0.5, min_margin=0.3)


def _p(**probs: float) -> np.ndarray:
    """A probability row from label=value pairs, the rest spread evenly."""
    p = np.array([probs.get(g, np.nan) for g in GESTURES])
    rest = 1 - np.nansum(p)
    p[np.isnan(p)] = rest / np.isnan(p).sum()
    return p


@pytest.mark.parametrize("probs, presence, found, reason", [
    (_p(Fist=0.9), 0.9, True, None),  # accepted
    (_p(Fist=0.9), 0.9, False, "no_hand"),
    (_p(Fist=0.9), 0.5, True, "low_presence"),
    (_p(**{"None": 0.8}), 0.9, True, "unknown_shape"),
    (_p(Fist=0.45, Palm=0.1), 0.9, True, "uncertain"),
    (_p(Fist=0.6, Palm=0.35), 0.9, True, "ambiguous"),
    (_p(Fist=0.5), 0.1, False, "no_hand"),  # the first rule of the table that applies names it
])
def test_reject_rule_rows(probs, presence, found, reason):
    code = reject_codes(probs[None], np.array([presence]), np.array([found]), RULE)[0]
    assert REASONS[code] == reason
    pred = predictions(probs[None], np.array([presence]), np.array([found]), RULE)[0]
    assert pred.reason == reason
    assert pred.gesture == ("Fist" if reason is None else "None")


def _model(seed: int = 0) -> GestureModel:
    rng = np.random.default_rng(seed)
    layers = ((rng.normal(size=(N_FEATURES, 8)).astype(np.float32), rng.normal(size=8).astype(np.float32)),
              (rng.normal(size=(8, len(GESTURES))).astype(np.float32), rng.normal(size=len(GESTURES)).astype(np.float32)))
    return GestureModel(rng.normal(size=N_FEATURES).astype(np.float32), np.ones(N_FEATURES, np.float32), layers,
                        RULE, {"training": {"seed": seed}})


def test_file_round_trip(tmp_path):
    m = _model()
    path = m.save(tmp_path / "m.npz")
    back = GestureModel.load(path)
    x = np.random.default_rng(1).normal(size=(5, N_FEATURES)).astype(np.float32)
    np.testing.assert_allclose(back.probabilities(x), m.probabilities(x), atol=1e-6)
    assert back.reject == RULE and back.meta["training"] == {"seed": 0} and back.meta["format"] == FORMAT
    assert back.path == path and back.parameters == N_FEATURES * 8 + 8 + 8 * 7 + 7


def _rewrite_meta(src, dst, **change):
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays["meta"].tobytes()) | change
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    with open(dst, "wb") as f:
        np.savez(f, **arrays)


@pytest.mark.parametrize("make, words", [
    (lambda p, good: None, "not found"),
    (lambda p, good: p.write_bytes(b"PK\x03\x04 truncated zip"), "not a readable"),
    (lambda p, good: p.write_text("just text"), "not a readable"),
    (lambda p, good: _rewrite_meta(good, p, format="something/9"), "not an hsi landmark gesture model"),
    (lambda p, good: _rewrite_meta(good, p, labels=["A", "B"]), "labels"),
    (lambda p, good: _rewrite_meta(good, p, feature_version="lm-0"), "retrain"),
    (lambda p, good: _rewrite_meta(good, p, layers=[N_FEATURES, 8, 9, 7]), "broken"),
    (lambda p, good: _rewrite_meta(good, p, reject={"min_confidence": 3}), "broken"),
])
def test_bad_files_are_one_line(tmp_path, make, words):
    good = _model().save(tmp_path / "good.npz")
    bad = tmp_path / "bad.npz"
    make(bad, good)
    with pytest.raises(ValueError) as e:
        GestureModel.load(bad)
    assert words in str(e.value) and "\n" not in str(e.value)


def test_a_zip_of_other_arrays_is_refused(tmp_path):
    p = tmp_path / "other.npz"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("x.npy", b"nonsense")
    with pytest.raises(ValueError, match="not a readable"):
        GestureModel.load(p)
