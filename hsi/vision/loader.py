"""One entry for "a classifier from this weights file": the runtime is chosen by the file.

    clf = load_classifier("weights/gesture_squeezenet.onnx")   # onnxruntime, no torch imported
    clf = load_classifier("weights/gesture_squeezenet.pt")     # torch (the `vision` extra)
    clf = load_classifier()                                    # $HSI_WEIGHTS, else the shipped .pt

Both classifiers give the same `Prediction` through the same pipeline and reject rule
(`hsi.vision.prediction`); the eyes (`hsi.vision.eyes.make_eyes`) and `hsi classify` take either.
"""

from __future__ import annotations

from pathlib import Path

from hsi.vision.config import RejectConfig
from hsi.vision.weights_path import default_weights_path

ONNX_SUFFIX = ".onnx"


def is_onnx(path: str | Path) -> bool:
    return Path(path).suffix.lower() == ONNX_SUFFIX


def load_classifier(path: str | Path | None = None, *, threads: int | None = None,
                    reject: RejectConfig | None = None):
    """A `GestureClassifier` (torch) for a `.pt` file, an `OnnxGestureClassifier` for a `.onnx`
    one; `path` None means $HSI_WEIGHTS or the shipped `.pt`. `threads`: torch's process-wide
    thread count when given, onnxruntime's per-session count (default one). One-line
    `ValueError` on a bad file."""
    p = Path(path) if path is not None else default_weights_path()
    if is_onnx(p):
        from hsi.vision.onnx_classifier import OnnxGestureClassifier

        return OnnxGestureClassifier.load(p, threads=threads or 1, reject=reject)
    from hsi.vision.classifier import GestureClassifier

    return GestureClassifier.load(p, threads=threads, reject=reject)
