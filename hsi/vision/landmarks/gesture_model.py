"""The landmark gesture model: a small MLP over `features`, its file, and its reject rule. Numpy
only: a robot's process loads and runs it without torch (training lives in
`hsi.vision.training.landmark_train`).

    model = GestureModel.load("weights/gesture_landmarks.npz")
    probs = model.probabilities(X)              # (N, D) features -> (N, 7), hsi.GESTURES order
    preds = predictions(probs, presence, found, model.reject)   # -> [hsi.vision.prediction.Prediction]

**The file** is an `.npz` (read with `allow_pickle=False`) holding

| array | what |
|---|---|
| `meta` | UTF-8 JSON: `format` (`hsi-landmark-gesture/1`), `labels` (must equal `hsi.GESTURES`), `feature_version` (must equal `features.FEATURE_VERSION`), `layers` (widths, input first), `reject` (`LandmarkRejectConfig`), `training` (provenance: data, sets, seed, config, figures) |
| `mean`, `scale` | (D,) feature standardisation: the network reads (x - mean) / scale |
| `W0`, `b0`, `W1`, `b1`, ... | the layers, (in, out) and (out,), ReLU between them, softmax after the last |
| `replay_points`, `_handedness`, `_labels`, `_sets`, `_letters`, `_names` | the training hands (canonical landmarks, float16) and where each came from (set, letter, `SET/LABEL/FILE`), replayed by `hsi adapt` so a new person does not make it forget the others |

**The reject rule** (`reject_codes`, `predictions`) turns a frame into "None" (no command) with a reason:

| reason | rule (`LandmarkRejectConfig`) |
|---|---|
| `no_hand` | the landmarker found no hand |
| `low_presence` | the landmark model's own hand-presence score is under `min_presence` |
| `unknown_shape` | the model's most probable label is None: a hand shape outside our vocabulary |
| `uncertain` | the top probability is under `min_confidence` |
| `ambiguous` | the top two probabilities are closer than `min_margin` |

`uncertain` and `ambiguous` abstain (a hand, but unsure: `hsi.vision.filter` lets a held gesture
stay); the others say positively that there is no command.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import Field, ValidationError

from hsi import GESTURES
from hsi.vision.config import _Frozen
from hsi.vision.landmarks.features import FEATURE_VERSION, N_FEATURES, features_batch
from hsi.vision.prediction import Prediction, softmax
from hsi.vision.weights_path import WEIGHTS_DIR

FORMAT = "hsi-landmark-gesture/1"
DEFAULT_MODEL = WEIGHTS_DIR / "gesture_landmarks.npz"
NONE = GESTURES.index("None")


class LandmarkRejectConfig(_Frozen):
    """When a hand's frame gives no command. The shipped values are chosen by
    `hsi.vision.training.landmark_train.choose_reject` on out-of-fold predictions (each set judged
    by a model that never saw it), never on the photos a figure is reported for."""

    min_presence: float = Field(0.5, ge=0, le=1, description="the landmark model's hand presence (0..1) below "
                                "which the hand is not believed")
    min_confidence: float = Field(0.6, ge=0, le=1, description="the most probable label's probability (0..1) below "
                                  "which the frame abstains")
    min_margin: float = Field(0.2, ge=0, le=1, description="least gap (0..1) between the two most probable labels")


REASONS = (None, "no_hand", "low_presence", "unknown_shape", "uncertain", "ambiguous")  # the rule's codes, 0: accepted


def reject_codes(probs: np.ndarray, presence: np.ndarray, found: np.ndarray, cfg: LandmarkRejectConfig) -> np.ndarray:
    """The reject rule on N hands at once: (N, 7) probabilities, (N,) presence, (N,) found ->
    (N,) int8 indices into `REASONS` (0: the model's label is the command). The first rule of the
    table that applies gives the reason."""
    top2 = np.sort(probs, axis=1)[:, -2:]
    rules = (~np.asarray(found, bool), np.asarray(presence) < cfg.min_presence, probs.argmax(1) == NONE,
             top2[:, 1] < cfg.min_confidence, top2[:, 1] - top2[:, 0] < cfg.min_margin)
    code = np.zeros(len(probs), np.int8)
    for k in range(len(rules), 0, -1):  # the last rule first, so the first that applies is kept
        code[rules[k - 1]] = k
    return code


def commands(probs: np.ndarray, presence: np.ndarray, found: np.ndarray, cfg: LandmarkRejectConfig) -> np.ndarray:
    """(N,) label indices commanded under the rule (`NONE` where there is no command)."""
    return np.where(reject_codes(probs, presence, found, cfg) == 0, probs.argmax(1), NONE)


def predictions(probs: np.ndarray, presence: np.ndarray, found: np.ndarray,
                cfg: LandmarkRejectConfig) -> list[Prediction]:
    """N hands' probabilities (rows of hands not found are ignored) -> N Predictions: the model's
    label, then the rule."""
    out = []
    for p, f, code in zip(probs, found, reject_codes(probs, presence, found, cfg)):
        if not f:
            out.append(Prediction("None", 1.0, {g: float(g == "None") for g in GESTURES}, "None", "no_hand"))
            continue
        i = int(p.argmax())
        out.append(Prediction(GESTURES[i] if code == 0 else "None", float(p[i]),
                              {g: float(v) for g, v in zip(GESTURES, p)}, GESTURES[i], REASONS[code]))
    return out


@dataclass(frozen=True)
class GestureModel:
    """Standardisation, MLP layers and reject rule; `meta` is the file's JSON (provenance)."""

    mean: np.ndarray  # (D,)
    scale: np.ndarray  # (D,)
    layers: tuple[tuple[np.ndarray, np.ndarray], ...]  # ((in, out) weights, (out,) bias), ...
    reject: LandmarkRejectConfig = LandmarkRejectConfig()
    meta: dict = field(default_factory=dict)
    replay: dict[str, np.ndarray] = field(default_factory=dict)  # replay_points / _handedness / _labels
    path: Path | None = None

    def logits(self, x: np.ndarray) -> np.ndarray:
        """(N, D) features -> (N, 7) logits."""
        h = (np.asarray(x, np.float32) - self.mean) / self.scale
        for k, (w, b) in enumerate(self.layers):
            h = h @ w + b
            if k < len(self.layers) - 1:
                h = np.maximum(h, 0.0)
        return h

    def probabilities(self, x: np.ndarray) -> np.ndarray:
        """(N, D) features -> (N, 7) probabilities, columns in `hsi.GESTURES` order."""
        if len(x) == 0:
            return np.zeros((0, len(GESTURES)), np.float32)
        return softmax(self.logits(x))

    @property
    def parameters(self) -> int:
        return int(sum(w.size + b.size for w, b in self.layers))

    def with_reject(self, reject: LandmarkRejectConfig) -> GestureModel:
        return GestureModel(self.mean, self.scale, self.layers, reject, self.meta, self.replay, self.path)

    def save(self, path: str | Path) -> Path:
        """Write the model (float32 arrays, the JSON meta with the reject rule) to `path`."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {**self.meta, "format": FORMAT, "labels": list(GESTURES), "feature_version": FEATURE_VERSION,
                "layers": [int(self.layers[0][0].shape[0])] + [int(w.shape[1]) for w, _ in self.layers],
                "reject": self.reject.model_dump()}
        arrays = {"meta": np.frombuffer(json.dumps(meta).encode(), np.uint8),
                  "mean": self.mean.astype(np.float32), "scale": self.scale.astype(np.float32), **self.replay}
        for k, (w, b) in enumerate(self.layers):
            arrays[f"W{k}"], arrays[f"b{k}"] = w.astype(np.float32), b.astype(np.float32)
        with open(path, "wb") as f:  # a file object: np.savez would append .npz to another suffix
            np.savez_compressed(f, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path | None = None) -> GestureModel:
        """The model at `path` (default: the shipped `weights/gesture_landmarks.npz`). A one-line
        `ValueError` for a missing, unreadable, foreign or inconsistent file."""
        path = Path(path) if path is not None else DEFAULT_MODEL
        if not path.is_file():
            raise ValueError(f"landmark gesture model not found: {path} (train one with "
                             "`hsi train --recognizer landmarks`)")
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
            meta = json.loads(arrays.pop("meta").tobytes().decode())
        except Exception as e:  # zipfile, numpy and json raise many types for a corrupt file
            raise ValueError(f"{path}: not a readable landmark gesture model ({type(e).__name__})") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise ValueError(f"{path}: not an hsi landmark gesture model (expected format {FORMAT})")
        if tuple(meta.get("labels", ())) != GESTURES:
            raise ValueError(f"{path}: labels {meta.get('labels')} differ from hsi.GESTURES {GESTURES}")
        if meta.get("feature_version") != FEATURE_VERSION:
            raise ValueError(f"{path}: features {meta.get('feature_version')!r}, this code computes "
                             f"{FEATURE_VERSION!r}: retrain with `hsi train --recognizer landmarks`")
        try:
            reject = LandmarkRejectConfig(**meta.get("reject", {}))
            n = len(meta["layers"]) - 1
            layers = tuple((arrays[f"W{k}"].astype(np.float32), arrays[f"b{k}"].astype(np.float32)) for k in range(n))
            mean, scale = arrays["mean"].astype(np.float32), arrays["scale"].astype(np.float32)
        except (KeyError, TypeError, ValidationError) as e:
            raise ValueError(f"{path}: broken landmark gesture model ({type(e).__name__}: "
                             f"{str(e).splitlines()[0][:120]})") from None
        widths = [N_FEATURES] + [len(b) for _, b in layers]
        if (mean.shape != (N_FEATURES,) or scale.shape != (N_FEATURES,) or widths[-1] != len(GESTURES)
                or any(w.shape != (a, b) for (w, _), a, b in zip(layers, widths, widths[1:]))):
            raise ValueError(f"{path}: layer shapes {[w.shape for w, _ in layers]} do not fit {N_FEATURES} "
                             f"features and {len(GESTURES)} labels")
        replay = {k: v for k, v in arrays.items() if k.startswith("replay_")}
        return cls(mean, scale, layers, reject, meta, replay, path)


def predict_hands(model: GestureModel, points: np.ndarray, handedness: np.ndarray, presence: np.ndarray,
                  found: np.ndarray) -> list[Prediction]:
    """N hands as arrays (the landmark cache's layout: (N, 21, 3) points, (N,) P(right), presence,
    and whether a hand was found at all) -> N Predictions under the model's reject rule."""
    return predictions(hand_probabilities(model, points, handedness, found), presence, found, model.reject)


def hand_probabilities(model: GestureModel, points: np.ndarray, handedness: np.ndarray,
                       found: np.ndarray) -> np.ndarray:
    """(N, 7) probabilities of N hands as arrays (rows of hands not found: zeros)."""
    found = np.asarray(found, bool)
    out = np.zeros((len(found), len(GESTURES)), np.float32)
    if found.any():
        out[found] = model.probabilities(features_batch(np.asarray(points)[found], np.asarray(handedness)[found]))
    return out
