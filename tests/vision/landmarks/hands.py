"""What the landmark tests (and scripts/bench_landmarks.py) share besides fixtures: where the
photos are, the hand's own scale, a hand that fills the frame."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

RGB_HANDS = Path(__file__).resolve().parents[3].parent / "shared" / "datasets" / "rgb-hands"
SETS = ("thanakrit", "hands4all", "hawkcodesz", "habul")


def palm_length(points: np.ndarray) -> float:
    """Wrist to the middle finger's MCP joint (px): the hand's own scale."""
    return float(np.linalg.norm(points[0, :2] - points[9, :2]))


def fill_frame(img: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The photo zoomed so that the hand's landmarks fill a 640x480 frame (10 % margin)."""
    (x0, y0), (x1, y1) = points[:, :2].min(0), points[:, :2].max(0)
    half_w = 0.55 * max(x1 - x0, (y1 - y0) * 4 / 3)
    zoom = 320 / half_w
    m = np.float32([[zoom, 0, 320 - zoom * (x0 + x1) / 2], [0, zoom, 240 - zoom * (y0 + y1) / 2]])
    return cv2.warpAffine(img, m, (640, 480), borderMode=cv2.BORDER_REPLICATE)
