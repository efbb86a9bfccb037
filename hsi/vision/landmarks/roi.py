"""Where the landmark model looks: a rotated square from a palm, or from last frame's landmarks.

Both follow MediaPipe (hand_landmark/*.pbtxt): a rotated rectangle around the evidence, turned so
that the wrist is at the bottom and the fingers at the top, then `RectTransformationCalculator`:
moved by `shift_y` of its height along its own axis (negative: towards the fingers), squared on
its longer side and scaled by `scale`.

- From a palm (`DetectionsToRectsCalculator`): the palm's box, turned by the vector from the
  wrist's centre (keypoint 0) to the middle finger's MCP joint (keypoint 2); scale 2.6, shift -0.5.
- From landmarks (`HandLandmarksToRectCalculator`): the rotation from the wrist (0) to the mean of
  the middle finger's MCP (9) and the midpoint of the index (5) and ring (13) MCPs; the rectangle
  bounds, in that rotated frame, twelve points that move little with the fingers (wrist, thumb
  CMC/MCP/IP, and each finger's MCP and PIP joints); scale 2.0, shift -0.1.
"""

from __future__ import annotations

import numpy as np

from hsi.vision.landmarks.config import RoiConfig
from hsi.vision.landmarks.palm import Palm
from hsi.vision.landmarks.square import RotatedSquare, rotation_matrix, upright_rotation

WRIST, INDEX_MCP, MIDDLE_MCP, RING_MCP = 0, 5, 9, 13
STABLE_POINTS = (0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18)  # the "partial landmarks" of the calculator


def transform(cx: float, cy: float, width: float, height: float, rotation: float, cfg: RoiConfig) -> RotatedSquare:
    """A rotated width x height rectangle (frame px) -> the shifted, squared, scaled crop."""
    shift = rotation_matrix(rotation) @ (0.0, cfg.shift_y * height)
    return RotatedSquare(cx + shift[0], cy + shift[1], max(width, height) * cfg.scale, rotation)


def palm_roi(palm: Palm, cfg: RoiConfig) -> RotatedSquare:
    """The landmark model's crop around a detected palm."""
    x0, y0, x1, y1 = (float(v) for v in palm.box)
    rotation = upright_rotation(palm.keypoints[0], palm.keypoints[2])
    return transform((x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0, rotation, cfg)


def landmarks_roi(points: np.ndarray, cfg: RoiConfig) -> RotatedSquare:
    """The next frame's crop from (21, 2+) landmarks in frame px."""
    p = np.asarray(points, np.float64)[:, :2]
    knuckles = ((p[INDEX_MCP] + p[RING_MCP]) / 2 + p[MIDDLE_MCP]) / 2
    rotation = upright_rotation(p[WRIST], knuckles)
    stable = p[list(STABLE_POINTS)]
    centre = (stable.min(0) + stable.max(0)) / 2
    r = rotation_matrix(rotation)
    local = (stable - centre) @ r  # each row r.T @ (p - centre): the points in the rectangle's own axes
    lo, hi = local.min(0), local.max(0)
    cx, cy = centre + r @ ((lo + hi) / 2)
    return transform(cx, cy, hi[0] - lo[0], hi[1] - lo[1], rotation, cfg)
