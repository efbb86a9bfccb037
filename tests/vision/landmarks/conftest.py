"""Shared fixtures of the landmark tests: the real rgb-hands photos and the shipped models."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hsi.sources import read_image
from hsi.vision.landmarks import load_landmarker
from tests.vision.landmarks.hands import RGB_HANDS, SETS

PER_SET = 5


@pytest.fixture(scope="session")
def rgb_hands() -> Path:
    """../shared/datasets/rgb-hands from the repository root. Missing data fails the tests that
    need it (a skip would hide a broken set-up)."""
    if not all((RGB_HANDS / s).is_dir() for s in SETS):
        pytest.fail(f"rgb-hands photos not found at {RGB_HANDS} (sets {', '.join(SETS)})", pytrace=False)
    return RGB_HANDS


@pytest.fixture(scope="session")
def photos(rgb_hands) -> dict[str, list[np.ndarray]]:
    """PER_SET colour photos of each set, spread evenly over its sorted files (so over its labels)."""
    out = {}
    for s in SETS:
        files = sorted((rgb_hands / s).glob("*/*.jpg"))
        out[s] = [read_image(files[i]) for i in np.linspace(0, len(files) - 1, PER_SET).astype(int)]
    return out


@pytest.fixture(scope="session")
def photo_reader():
    """The shipped models in photo mode (no tracking: no state between calls but the counters)."""
    return load_landmarker(threads=1, tracking=False)


@pytest.fixture(scope="session")
def found(photos, photo_reader):
    """(set, photo, HandLandmarks) for every sample photo in which the photo reader finds a hand."""
    return [(s, img, hand) for s, imgs in photos.items() for img in imgs if (hand := photo_reader.find(img))]
