"""The classifier API: any frame in, a gesture (or an abstention) with its probabilities out.

    clf = GestureClassifier.load()          # shipped weights (weights/gesture_squeezenet.pt)
    p = clf.predict(frame)                  # greyscale or BGR uint8 numpy image, any size
    p.gesture, p.confidence, p.probs        # "Fist", 0.98, {"C": 0.001, ...}
    p.raw, p.reason                         # the model's own top label; why it was rejected, if it was
    clf.predict_batch([frame, ...])         # same, batched for throughput

Every frame passes `hsi.vision.preprocess.preprocess_with_geometry`, the pipeline the model was
trained on. The reject rule then turns a frame into "None" (no command): its table is in
`hsi.vision.prediction`, the torch-free half this classifier shares with the onnxruntime one
(`hsi.vision.onnx_classifier`, for a robot's process).

A hand half out of the frame, or a shape like no hand, is left to the model: it was trained to
call such frames None (soft targets by visible share) and its confidence drops on them.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from hsi.vision.config import PreprocessConfig, RejectConfig
from hsi.vision.model import SqueezeNet
from hsi.vision.prediction import Classifies, Prediction, batch_inputs, reject_reason
from hsi.vision.preprocess import HandGeometry
from hsi.vision.weights import default_weights_path, load_weights

__all__ = ["GestureClassifier", "Prediction", "reject_reason"]  # the last two live in hsi.vision.prediction


class GestureClassifier(Classifies):
    """A trained SqueezeNet behind the shared silhouette pipeline and the reject rule (CPU)."""

    def __init__(self, model: SqueezeNet, preprocess_cfg: PreprocessConfig = PreprocessConfig(),
                 path: Path | None = None, reject: RejectConfig = RejectConfig()) -> None:
        self.model = model.eval()
        self.preprocess_cfg = preprocess_cfg
        self.path = path
        self.reject = reject
        self._frozen: torch.jit.ScriptModule | None = None

    @classmethod
    def load(cls, path: str | Path | None = None, *, threads: int | None = None,
             reject: RejectConfig | None = None) -> GestureClassifier:
        """Load weights from `path` (default: $HSI_WEIGHTS or the shipped weights). `threads` sets
        torch's intra-op thread count (process-wide) when given. `ValueError` on a bad file."""
        if threads is not None:
            torch.set_num_threads(threads)
        p = Path(path) if path is not None else default_weights_path()
        model, pre, rej = load_weights(p)
        return cls(model, pre, p, reject or rej)

    @property
    def input_size(self) -> int:
        return self.model.cfg.input_size

    def analyse(self, frames: Sequence[np.ndarray]) -> tuple[torch.Tensor, list[HandGeometry]]:
        """Frames -> ((B, 1, S, S) model input, what the pipeline found in each)."""
        x, geoms = batch_inputs(frames, self.input_size, self.preprocess_cfg)
        return torch.from_numpy(x), geoms

    def inputs(self, frames: Sequence[np.ndarray]) -> torch.Tensor:
        """Frames -> (B, 1, S, S) model input through the shared pipeline."""
        return self.analyse(frames)[0]

    @torch.inference_mode()
    def _net(self):
        """The model traced and frozen for inference (1.6x faster at batch 1 on one thread here
        than eager mode, same outputs to 1e-6), made on first use; eager if tracing fails. Call
        `refresh()` after changing `model`'s weights."""
        if self._frozen is None:
            # TorchScript is deprecated from torch 2.13 on (it warns) but still the fastest here:
            # torch.compile needs a C++ compiler at run time and tens of seconds at start. When
            # tracing goes away, the fallback below keeps the classifier correct.
            try:
                s = self.input_size
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", DeprecationWarning)
                    self._frozen = torch.jit.freeze(torch.jit.trace(self.model.eval(), torch.zeros(1, 1, s, s)))
            except Exception:  # an unusual torch build: eager mode is correct, only slower
                self._frozen = self.model
        return self._frozen

    def refresh(self) -> None:
        """Forget the frozen copy of the model (after fine-tuning `model` in place)."""
        self._frozen = None

    @torch.inference_mode()
    def logits(self, x: np.ndarray | torch.Tensor) -> np.ndarray:
        """(B, 1, S, S) float32 model input -> (B, 7) logits, by the network `predict` uses
        (as `OnnxGestureClassifier.logits`: benches time and compare the two on one input)."""
        return self._net()(torch.as_tensor(x)).numpy()

    @torch.inference_mode()
    def _probs(self, x: torch.Tensor) -> np.ndarray:
        return torch.softmax(self._net()(x), dim=1).numpy()


