"""What every classifier does around its network, whatever runs it (torch or onnxruntime): no torch.

    x, geoms = batch_inputs(frames, size, cfg)   # (B, 1, S, S) float32 in [0, 1], what each frame showed
    probs = softmax(logits)                      # (B, 7), columns in `hsi.GESTURES` order
    predictions(probs, geoms, reject)            # [Prediction, ...]: the reject rule applied

The torch classifier (`hsi.vision.classifier`) and the onnxruntime one (`hsi.vision.onnx_classifier`)
differ only in the function that turns `x` into logits; the pipeline before it and the rule after it
are these, so both give the same answer on the same frame. A robot's process imports this module
without torch.

The reject rule turns a frame into "None" (no command) when

| reason | rule (`RejectConfig`) |
|---|---|
| `no_hand` | the pipeline found no component large enough for a hand |
| `two_blobs` | a second blob at least `max_second` of the hand's area (two hands, a hand and a face) |
| `uncertain` | the top probability is under `min_confidence` |
| `ambiguous` | the top two probabilities are closer than `min_margin` |
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from hsi import GESTURES
from hsi.vision.config import PreprocessConfig, RejectConfig
from hsi.vision.preprocess import HandGeometry, preprocess_with_geometry

_NONE = GESTURES.index("None")


@dataclass(frozen=True)
class Prediction:
    gesture: str  # one of hsi.GESTURES: the command, "None" when there is none or the rule abstains
    confidence: float  # probability of `raw`, 0..1
    probs: dict[str, float]  # every label's probability, summing to 1
    raw: str = ""  # the model's most probable label, before the reject rule
    reason: str | None = None  # why there is no command (table above); None if accepted or the model says None


def batch_inputs(frames: Sequence[np.ndarray], size: int,
                 cfg: PreprocessConfig) -> tuple[np.ndarray, list[HandGeometry]]:
    """Frames (any size, greyscale or BGR uint8) -> ((B, 1, size, size) float32 model input in
    [0, 1], what the pipeline found in each), through `hsi.vision.preprocess`."""
    done = [preprocess_with_geometry(f, size, cfg) for f in frames]
    return np.stack([x for x, _ in done])[:, None], [g for _, g in done]


def softmax(logits: np.ndarray) -> np.ndarray:
    """(B, K) logits -> (B, K) float32 probabilities (max-shifted, as torch.softmax)."""
    z = np.asarray(logits, np.float32)
    e = np.exp(z - z.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def reject_reason(p: np.ndarray, geom: HandGeometry, cfg: RejectConfig) -> str | None:
    """The reject rule on one frame's probabilities (K,) and geometry; None = accept."""
    if not geom.found:
        return "no_hand"
    if geom.second >= cfg.max_second:
        return "two_blobs"
    top2 = np.sort(p)[-2:]
    if top2[1] < cfg.min_confidence:
        return "uncertain"
    if top2[1] - top2[0] < cfg.min_margin:
        return "ambiguous"
    return None


def decide(p: np.ndarray, geom: HandGeometry, cfg: RejectConfig) -> Prediction:
    """One frame's probabilities (K,) and geometry -> its Prediction (the model's label, then the rule)."""
    i = int(p.argmax())
    raw = GESTURES[i]
    reason = "no_hand" if not geom.found else reject_reason(p, geom, cfg) if i != _NONE else None
    return Prediction("None" if reason or i == _NONE else raw, float(p[i]),
                      {g: float(v) for g, v in zip(GESTURES, p)}, raw, reason)


def predictions(probs: np.ndarray, geoms: Sequence[HandGeometry], cfg: RejectConfig) -> list[Prediction]:
    """(B, K) probabilities and B geometries -> B Predictions."""
    return [decide(p, g, cfg) for p, g in zip(probs, geoms)]


class Classifies:
    """What both classifiers (torch's `hsi.vision.classifier.GestureClassifier`, onnxruntime's
    `hsi.vision.onnx_classifier.OnnxGestureClassifier`) answer, from their own ``inputs``,
    ``analyse`` (inputs and hand geometries), ``_probs`` (inputs -> probabilities) and ``reject``."""

    reject: RejectConfig

    def probabilities(self, frames: Sequence[np.ndarray]) -> np.ndarray:
        """(B, 7) class probabilities of `frames` (no reject rule), columns in `hsi.GESTURES` order."""
        if len(frames) == 0:
            return np.zeros((0, len(GESTURES)), np.float32)
        return self._probs(self.inputs(frames))

    def predict(self, frame: np.ndarray) -> Prediction:
        return self.predict_batch([frame])[0]

    def predict_batch(self, frames: Sequence[np.ndarray]) -> list[Prediction]:
        if len(frames) == 0:
            return []
        x, geoms = self.analyse(frames)
        return predictions(self._probs(x), geoms, self.reject)

