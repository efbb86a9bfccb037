"""What the landmark tests share besides fixtures: where the photos are, the hand's own scale."""

from __future__ import annotations

from pathlib import Path

import numpy as np

RGB_HANDS = Path(__file__).resolve().parents[3].parent / "shared" / "datasets" / "rgb-hands"
SETS = ("thanakrit", "hands4all", "hawkcodesz", "habul")


def palm_length(points: np.ndarray) -> float:
    """Wrist to the middle finger's MCP joint (px): the hand's own scale."""
    return float(np.linalg.norm(points[0, :2] - points[9, :2]))
