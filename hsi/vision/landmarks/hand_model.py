"""The landmark model: 21 hand points, a presence score and handedness from a 224x224 crop.

    points, presence, handedness = HandModel(session).run(rgb, square)

The crop is the rotated square resampled with replicated edges (`ImageToTensorCalculator`'s
default border, hand_landmark_cpu.pbtxt), RGB in [0, 1]. The model's outputs, as named by
scripts/convert_hand_models.py:

| output | shape | meaning |
|---|---|---|
| `landmarks` | (1, 63) | 21 x (x, y, z) in crop pixels; z in crop pixels times 0.4 (`normalize_z`), relative to the wrist, smaller is nearer |
| `presence` | (1, 1) | probability (already a sigmoid) that a hand is in the crop |
| `handedness` | (1, 1) | MediaPipe's score of the label "Left" (handedness.txt's first line) *for a mirrored image*; see `HandLandmarks.handedness` |
| `world_landmarks` | (1, 63) | metric 3-D points (m) about the hand's centre: not used here |

`run` projects the points back to frame pixels (`LandmarkProjectionCalculator`); z is scaled
like x and y, so all three are frame pixels.
"""

from __future__ import annotations

import cv2
import numpy as np

from hsi.vision.landmarks.square import RotatedSquare

INPUT = "image"
OUTPUTS = ("landmarks", "presence", "handedness")
NUM_POINTS = 21


class HandModel:
    """The landmark model behind its crop and projection."""

    def __init__(self, session, input_size: int = 224, z_scale: float = 0.4) -> None:
        self.session = session
        self.size = input_size
        self.z_scale = z_scale

    def run(self, rgb: np.ndarray, square: RotatedSquare) -> tuple[np.ndarray, float, float]:
        """(H, W, 3) uint8 RGB frame and the square to look in -> ((21, 3) float32 frame px,
        presence 0..1, the model's raw handedness score 0..1)."""
        tensor = square.crop(rgb, self.size, cv2.BORDER_REPLICATE).astype(np.float32) / 255.0
        raw, presence, handedness = self.session.run(list(OUTPUTS), {INPUT: tensor[None]})
        crop = raw.reshape(NUM_POINTS, 3).astype(np.float64) / self.size  # x, y in [0, 1] of the crop
        points = np.empty((NUM_POINTS, 3), np.float32)
        points[:, :2] = square.to_frame(crop[:, :2])
        points[:, 2] = crop[:, 2] / self.z_scale * square.side
        return points, float(presence.ravel()[0]), float(handedness.ravel()[0])
