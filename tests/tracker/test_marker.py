"""The marker mounting convention: corners in ArUco order <-> robot pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsi.geometry import wrap
from hsi.tracker.marker import marker_corners, pose_from_corners


def test_corners_of_a_marker_facing_plus_x():
    # Top edge (TL, TR) at the front, x + s/2; TL on the robot's left (+y), seen from above.
    c = marker_corners(1.0, 2.0, 0.0, 0.2)
    assert c == pytest.approx(np.array([(1.1, 2.1), (1.1, 1.9), (0.9, 1.9), (0.9, 2.1)]))


def test_corners_of_a_marker_facing_plus_y():
    c = marker_corners(0.0, 0.0, math.pi / 2, 2.0)
    assert c == pytest.approx(np.array([(-1, 1), (1, 1), (1, -1), (-1, -1)]), abs=1e-12)


def test_pose_from_corners_inverts_marker_corners():
    rng = np.random.default_rng(3)
    for _ in range(100):
        x, y, theta, side = rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi), rng.uniform(0.05, 0.5)
        px, py, pt, ps = pose_from_corners(marker_corners(x, y, theta, side))
        assert (px, py, ps) == pytest.approx((x, y, side), abs=1e-12)
        assert wrap(pt - theta) == pytest.approx(0.0, abs=1e-12)
