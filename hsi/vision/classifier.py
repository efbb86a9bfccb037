"""The classifier API: any frame in, a gesture label with its confidence and probabilities out.

    clf = GestureClassifier.load()          # shipped weights (weights/gesture_squeezenet.pt)
    p = clf.predict(frame)                  # greyscale or BGR uint8 numpy image, any size
    p.gesture, p.confidence, p.probs        # "Fist", 0.98, {"C": 0.001, ...}
    clf.predict_batch([frame, ...])         # same, batched for throughput

Every frame passes `hsi.vision.preprocess.preprocess`, the pipeline the model was trained on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from hsi import GESTURES
from hsi.vision.config import PreprocessConfig
from hsi.vision.model import SqueezeNet
from hsi.vision.preprocess import preprocess
from hsi.vision.weights import default_weights_path, load_weights


@dataclass(frozen=True)
class Prediction:
    gesture: str  # one of hsi.GESTURES
    confidence: float  # probability of `gesture`, 0..1
    probs: dict[str, float]  # every label's probability, summing to 1


class GestureClassifier:
    """A trained SqueezeNet behind the shared silhouette pipeline (inference only, CPU)."""

    def __init__(self, model: SqueezeNet, preprocess_cfg: PreprocessConfig = PreprocessConfig(),
                 path: Path | None = None) -> None:
        self.model = model.eval()
        self.preprocess_cfg = preprocess_cfg
        self.path = path

    @classmethod
    def load(cls, path: str | Path | None = None, *, threads: int | None = None) -> GestureClassifier:
        """Load weights from `path` (default: $HSI_WEIGHTS or the shipped weights). `threads` sets
        torch's intra-op thread count (process-wide) when given. `ValueError` on a bad file."""
        if threads is not None:
            torch.set_num_threads(threads)
        p = Path(path) if path is not None else default_weights_path()
        model, pre = load_weights(p)
        return cls(model, pre, p)

    @property
    def input_size(self) -> int:
        return self.model.cfg.input_size

    def inputs(self, frames: Sequence[np.ndarray]) -> torch.Tensor:
        """Frames -> (B, 1, S, S) model input through the shared pipeline."""
        return torch.from_numpy(np.stack([preprocess(f, self.input_size, self.preprocess_cfg) for f in frames])[:, None])

    @torch.inference_mode()
    def probabilities(self, frames: Sequence[np.ndarray]) -> np.ndarray:
        """(B, 7) class probabilities of `frames`, columns in `hsi.GESTURES` order."""
        if len(frames) == 0:
            return np.zeros((0, len(GESTURES)), np.float32)
        return torch.softmax(self.model(self.inputs(frames)), dim=1).numpy()

    def predict(self, frame: np.ndarray) -> Prediction:
        return self.predict_batch([frame])[0]

    def predict_batch(self, frames: Sequence[np.ndarray]) -> list[Prediction]:
        return [_prediction(p) for p in self.probabilities(frames)]


def _prediction(p: np.ndarray) -> Prediction:
    i = int(p.argmax())
    return Prediction(GESTURES[i], float(p[i]), {g: float(v) for g, v in zip(GESTURES, p)})
