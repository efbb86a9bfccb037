"""A camera frame as both models want it: RGB uint8, three channels.

OpenCV's frames are BGR; MediaPipe's models were trained on RGB. A greyscale frame ((H, W) or
(H, W, 1)) becomes three equal channels, optionally after a contrast normalisation
(`grey_contrast`; off by default: on our greyscale photos both global equalisation and CLAHE
find fewer hands than the plain grey frame; the figures are in docs/results.md, from
scripts/bench_landmarks.py).
"""

from __future__ import annotations

import cv2
import numpy as np

from hsi.vision.landmarks.config import GreyContrast


def is_grey(frame: np.ndarray) -> bool:
    return frame.ndim == 2 or (frame.ndim == 3 and frame.shape[2] == 1)


def normalize_grey(grey: np.ndarray, how: GreyContrast) -> np.ndarray:
    """(H, W) uint8 -> (H, W) uint8 with its contrast normalised."""
    if how == "equalize":
        return cv2.equalizeHist(grey)
    if how == "clahe":  # OpenCV's usual settings: clip 2, 8 x 8 tiles
        return cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(grey)
    return grey


def model_rgb(frame: np.ndarray, grey_contrast: GreyContrast = "none") -> np.ndarray:
    """uint8 BGR (H, W, 3) or grey (H, W) / (H, W, 1) -> (H, W, 3) uint8 RGB. A one-line
    `ValueError` for anything else."""
    frame = np.asarray(frame)
    if frame.dtype != np.uint8 or frame.ndim not in (2, 3) or (frame.ndim == 3 and frame.shape[2] not in (1, 3)):
        raise ValueError(f"expected a uint8 frame of shape (H, W), (H, W, 1) or (H, W, 3), "
                         f"got {frame.dtype} {frame.shape}")
    if min(frame.shape[:2]) < 1:
        raise ValueError(f"empty frame {frame.shape}")
    if is_grey(frame):
        grey = normalize_grey(np.ascontiguousarray(frame.reshape(frame.shape[:2])), grey_contrast)
        return cv2.cvtColor(grey, cv2.COLOR_GRAY2RGB)
    return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
