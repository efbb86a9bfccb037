"""Shared fixtures of the tracker tests: a world, a tilted synthetic camera and its calibration."""

from __future__ import annotations

import pytest

from hsi.config import load_world
from hsi.tracker.render import Camera, arena_camera, true_calibration


@pytest.fixture(scope="session")
def world():
    return load_world("testbed3")  # 2.5 x 2.5 m, one wall with an opening


@pytest.fixture(scope="session")
def camera(world) -> Camera:
    """Not pixel-aligned: turned 30 deg about the vertical and tilted 20 deg, 2.5 m up, so the
    floor reaches the image through a perspective homography (markers 27-35 px across)."""
    return arena_camera(world, width=1280, height=960, yaw_deg=30.0, tilt_deg=20.0)


@pytest.fixture(scope="session")
def calib(camera):
    return true_calibration(camera)
