"""Where the classifier's weights are, without torch: the shipped files and $HSI_WEIGHTS.

    default_weights_path()   # $HSI_WEIGHTS if set, else weights/gesture_squeezenet.pt
    DEFAULT_ONNX             # weights/gesture_squeezenet.onnx: the same model for onnxruntime

`hsi.vision.weights` (torch) reads and writes the `.pt` files; `hsi.vision.onnx_classifier`
reads the `.onnx` ones; `hsi.vision.loader.load_classifier` picks between them by suffix.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "gesture_squeezenet.pt"
DEFAULT_ONNX = WEIGHTS_DIR / "gesture_squeezenet.onnx"
ENV_VAR = "HSI_WEIGHTS"


def default_weights_path() -> Path:
    return Path(os.environ[ENV_VAR]) if os.environ.get(ENV_VAR) else DEFAULT_WEIGHTS


def sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()
