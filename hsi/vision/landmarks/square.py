"""A rotated square region of a frame, and the crop that turns it into a model's input.

Coordinates are continuous frame pixels: x right, y down, the pixel in column j and row i covers
[j, j+1) x [i, i+1) (MediaPipe's normalised coordinates times the frame size). A square's
`rotation` (radians) turns its own axes into the frame's: its "up" (towards the fingers, the
model input's top) points along (sin r, -cos r), so r = 0 is upright and r = pi/2 has the
fingers pointing right. A model input of side S maps (u, v) in [0, 1]^2 to

    frame = centre + R(r) @ ((u - 0.5) * side, (v - 0.5) * side),   R(r) = [[cos r, -sin r], [sin r, cos r]]

MediaPipe's letterboxing of the whole frame is the upright square of side max(W, H) at the
frame's centre with a black border; its `LandmarkProjectionCalculator` and
`DetectionLetterboxRemovalCalculator` are `to_frame` below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


def normalize_radians(angle: float) -> float:
    """The same angle in [-pi, pi)."""
    return angle - 2 * math.pi * math.floor((angle + math.pi) / (2 * math.pi))


def rotation_matrix(rotation: float) -> np.ndarray:
    """(2, 2) float64 R(rotation) in frame coordinates (y down)."""
    c, s = math.cos(rotation), math.sin(rotation)
    return np.array([[c, -s], [s, c]])


def upright_rotation(start: np.ndarray, end: np.ndarray) -> float:
    """The rotation that makes the vector start -> end (frame px) point up in the crop
    (MediaPipe's target angle of 90 degrees: `DetectionsToRectsCalculator`)."""
    dx, dy = float(end[0] - start[0]), float(end[1] - start[1])
    return normalize_radians(math.pi / 2 - math.atan2(-dy, dx))


@dataclass(frozen=True)
class RotatedSquare:
    """A square of `side` px centred at (`cx`, `cy`) frame px, turned by `rotation` radians."""

    cx: float
    cy: float
    side: float
    rotation: float = 0.0

    @classmethod
    def around_frame(cls, width: int, height: int, border: float = 0.0) -> RotatedSquare:
        """The letterbox square of a W x H frame; `border` widens it by that fraction of the
        longer side on each side (the frame then fills 1 / (1 + 2 border) of it)."""
        return cls(width / 2, height / 2, max(width, height) * (1 + 2 * border))

    def to_frame(self, uv: np.ndarray) -> np.ndarray:
        """(..., 2) model-input coordinates in [0, 1] -> (..., 2) float32 frame px."""
        local = (np.asarray(uv, np.float64) - 0.5) * self.side
        return (local @ rotation_matrix(self.rotation).T + (self.cx, self.cy)).astype(np.float32)

    def corners(self) -> np.ndarray:
        """(4, 2) float32 frame px of the corners: top-left, top-right, bottom-right, bottom-left
        of the model input."""
        return self.to_frame(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float64))

    def crop(self, image: np.ndarray, size: int, border: int = cv2.BORDER_CONSTANT) -> np.ndarray:
        """The square resampled to `size` x `size` (bilinear), what lies outside the frame filled by
        `border` (black, or `cv2.BORDER_REPLICATE`)."""
        a = rotation_matrix(self.rotation).T * (size / self.side)  # frame px -> input px
        b = size / 2 - a @ (self.cx, self.cy)
        # cv2 puts pixel centres at integers, this module at +0.5: shift both ends by half a pixel
        b = b + a @ (0.5, 0.5) - 0.5
        return cv2.warpAffine(image, np.hstack([a, b[:, None]]), (size, size), flags=cv2.INTER_LINEAR,
                              borderMode=border, borderValue=0)
