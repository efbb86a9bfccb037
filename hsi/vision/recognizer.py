"""Which recognizer reads the frames (``--recognizer``), and which one a source gets by default.

| `Recognizer` | reads | what runs |
|---|---|---|
| ``silhouette`` | black-and-white silhouettes: rendered, the datasets, a camera before a black background | the paper's SqueezeNet on the silhouette (`hsi.vision.loader.load_classifier`: torch or onnxruntime) |
| ``landmarks`` | colour frames of an ordinary room (a webcam, a phone's video) | MediaPipe's palm detector and hand-landmark model, then a small classifier over the 21 landmarks (`hsi.vision.landmarks`, onnxruntime, no torch) |

Both answer `predict(frame) -> Prediction` (`hsi.vision.prediction`) with the same reasons for no
command, so the eyes and their temporal filter take either (`hsi.vision.eyes.make_eyes`).

`default_recognizer(source)`: a live camera, and a video, folder or image whose first picture is
in colour (`hsi.sources.is_colour`), get ``landmarks``; greyscale pictures and rendered hands get
``silhouette`` (the paper's path, unchanged).
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from hsi.config import Recognizer
from hsi.sources import FrameSource, is_colour
from hsi.vision.prediction import Prediction

__all__ = ["Recognizer", "Recognizes", "default_recognizer", "load_recognizer"]


class Recognizes(Protocol):
    """A recognizer: one frame (any size, greyscale or BGR uint8) -> its prediction."""

    def predict(self, frame: np.ndarray) -> Prediction: ...


def default_recognizer(source: FrameSource | None) -> Recognizer:
    """The recognizer for ``source`` when none is asked for (see the module docstring); None (a
    scripted hand, a simulated robot camera) is silhouettes."""
    if source is None:
        return Recognizer.SILHOUETTE
    if source.is_camera:
        return Recognizer.LANDMARKS
    first = source.peek()
    return Recognizer.LANDMARKS if first is not None and is_colour(first) else Recognizer.SILHOUETTE


def load_recognizer(recognizer: Recognizer, weights: str | Path | None = None, *, threads: int = 1,
                    tracking: bool = True) -> Recognizes:
    """The recognizer's models, loaded: ``weights`` is the silhouette classifier (``.pt`` or
    ``.onnx``; default $HSI_WEIGHTS, else the shipped ``.pt``) or the landmark classifier (default:
    the shipped one). ``tracking``: landmarks only, the hand's box from the previous frame instead
    of the palm detector on every frame. One-line `ValueError` on a bad file."""
    if recognizer is Recognizer.SILHOUETTE:
        from hsi.vision.loader import load_classifier

        return load_classifier(weights, threads=threads)
    from hsi.vision.landmarks.recognizer import load_recognizer as load_landmarks

    return load_landmarks(path=weights, threads=threads, tracking=tracking)
