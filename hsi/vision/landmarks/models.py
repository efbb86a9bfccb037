"""The shipped hand models (weights/hands/) and the one way to open them.

    lm = load_landmarker()                              # the shipped pair, one thread, tracking on
    lm = load_landmarker(palm_model=p, hand_model=q)    # other files of the same format

weights/hands/ holds MediaPipe's palm detector and landmark model converted to ONNX by
scripts/convert_hand_models.py (provenance, licence and checksums: weights/hands/NOTICE and
manifest.json). Each file must have the input and outputs that script names; anything else is
a one-line `ValueError` naming the file.
"""

from __future__ import annotations

from pathlib import Path

import hsi.vision.landmarks.hand_model as hand_io
import hsi.vision.landmarks.palm as palm_io
from hsi.vision.landmarks.config import LandmarkerConfig
from hsi.vision.landmarks.landmarker import HandLandmarker
from hsi.vision.onnx_session import open_session
from hsi.vision.weights_path import WEIGHTS_DIR

HANDS_DIR = WEIGHTS_DIR / "hands"
DEFAULT_PALM = HANDS_DIR / "palm_detection_lite.onnx"  # lite models: why, in docs/recognition.md
DEFAULT_HAND = HANDS_DIR / "hand_landmark_lite.onnx"
HINT = "run scripts/convert_hand_models.py, or restore weights/hands/ from git"


def _session(path: Path, threads: int, io, side: int):
    """A session on `path` whose input and outputs are those `io` (a model module) names."""
    session = open_session(path, threads, what="hand model file", hint=HINT)
    inputs = session.get_inputs()
    names = {o.name for o in session.get_outputs()}
    if (len(inputs) != 1 or inputs[0].name != io.INPUT or list(inputs[0].shape) != [1, side, side, 3]
            or not set(io.OUTPUTS) <= names):
        raise ValueError(f"{path}: expected input '{io.INPUT}' [1, {side}, {side}, 3] and outputs "
                         f"{list(io.OUTPUTS)}, got "
                         f"{[(i.name, i.shape) for i in inputs]} -> {sorted(names)}")
    return session


def load_landmarker(threads: int = 1, tracking: bool = True, *, palm_model: str | Path | None = None,
                    hand_model: str | Path | None = None,
                    config: LandmarkerConfig = LandmarkerConfig()) -> HandLandmarker:
    """A `HandLandmarker` on onnxruntime with `threads` threads per model (one: a robot's other work
    keeps its core). `palm_model` / `hand_model` default to the shipped files."""
    palm = _session(Path(palm_model or DEFAULT_PALM), threads, palm_io, config.palm.anchors.input_size)
    hand = _session(Path(hand_model or DEFAULT_HAND), threads, hand_io, config.landmark_size)
    return HandLandmarker(palm_io.PalmDetector(palm, config.palm),
                          hand_io.HandModel(hand, config.landmark_size, config.z_scale),
                          config, tracking)
