"""Gestures from colour frames: hand landmarks (`hsi.vision.landmarks.HandLandmarker`), then the
landmark gesture model (`gesture_model`), behind the surface the eyes use from the silhouette
classifiers (`predict`, `predict_batch`, `path`). Numpy and onnxruntime only, no torch.

    rec = load_recognizer()                       # shipped model, one thread, tracking (live video)
    p = rec.predict(frame)                        # hsi.vision.prediction.Prediction
    rec.last_hand                                 # the HandLandmarks the frame gave (None: no hand), to draw
    rec.predict_batch(photos)                     # independent photos: no tracking between them
    rec.reset()                                   # a new scene: forget the tracked hand

With `tracking` on, `predict` follows the hand from frame to frame (the landmarker runs its palm
detector only when it loses the hand), as live video wants; `predict_batch` always treats its
frames as unrelated photos, each given whole to the detector.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from hsi.vision.landmarks.gesture_model import GestureModel, predict_hands
from hsi.vision.prediction import Prediction

if TYPE_CHECKING:
    from hsi.vision.landmarks import HandLandmarker, HandLandmarks


def hands_arrays(hands: Sequence[HandLandmarks | None]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hands (None where none was found) -> the arrays `predict_hands` reads: (N, 21, 3) points
    (NaN where no hand), (N,) handedness, presence, found."""
    found = np.array([h is not None for h in hands], bool)
    points = np.full((len(hands), 21, 3), np.nan, np.float32)
    handedness, presence = np.zeros(len(hands), np.float32), np.zeros(len(hands), np.float32)
    for i, h in enumerate(hands):
        if h is not None:
            points[i], handedness[i], presence[i] = h.points, h.handedness, h.presence
    return points, handedness, presence, found


class LandmarkRecognizer:
    """A landmarker and a landmark gesture model: frames in, `Prediction`s out."""

    def __init__(self, landmarker: HandLandmarker, model: GestureModel, *, tracking: bool = True) -> None:
        self.landmarker = landmarker
        self.model = model
        self.tracking = tracking
        self.last_hand: HandLandmarks | None = None

    @property
    def path(self) -> Path | None:
        """The gesture model's file."""
        return self.model.path

    @property
    def reject(self):
        return self.model.reject

    def classify(self, hands: Sequence[HandLandmarks | None]) -> list[Prediction]:
        """The gesture model and reject rule alone, on hands the landmarker already gave."""
        return predict_hands(self.model, *hands_arrays(hands))

    def predict(self, frame: np.ndarray) -> Prediction:
        """One frame (uint8 BGR or grey) -> its Prediction; a video frame when `tracking`."""
        if not self.tracking:
            self.landmarker.reset()
        self.last_hand = self.landmarker.find(frame)
        return self.classify([self.last_hand])[0]

    def predict_batch(self, frames: Sequence[np.ndarray]) -> list[Prediction]:
        """Unrelated photos -> their Predictions, each given whole to the palm detector."""
        hands = []
        for f in frames:
            self.landmarker.reset()
            hands.append(self.landmarker.find(f))
        if hands:
            self.last_hand = hands[-1]
        return self.classify(hands)

    def reset(self) -> None:
        """Forget the tracked hand (a new scene, a new person)."""
        self.landmarker.reset()
        self.last_hand = None


def load_recognizer(path: str | Path | None = None, threads: int = 1, tracking: bool = True) -> LandmarkRecognizer:
    """The landmarker on `threads` onnxruntime threads and the gesture model at `path` (default:
    weights/gesture_landmarks.npz). A one-line `ValueError` on a bad model file."""
    from hsi.vision.landmarks import load_landmarker

    model = GestureModel.load(path)
    return LandmarkRecognizer(load_landmarker(threads=threads, tracking=tracking), model, tracking=tracking)
