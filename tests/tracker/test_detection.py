"""ArUco detection on rendered overhead frames: known poses are recovered, odd frames handled."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsi.tracker.aruco import FrameError, MarkerTracker
from hsi.geometry import wrap
from hsi.tracker.render import PlacedMarker, random_poses, render, render_world, true_calibration


def local_scale(calib, pixel) -> float:
    """Floor metres per image pixel around ``pixel`` (sqrt of the map's Jacobian determinant)."""
    p = np.array([pixel, (pixel[0] + 1, pixel[1]), (pixel[0], pixel[1] + 1)], dtype=float)
    f = calib.to_floor(p)
    (a, b), (c, d) = f[1] - f[0], f[2] - f[0]
    return math.sqrt(abs(a * d - b * c))


def test_recovers_known_poses_through_a_tilted_camera(world, camera, calib):
    tracker = MarkerTracker(calib)
    rng = np.random.default_rng(11)
    pos_err, pos_bound, head_err, head_bound = [], [], [], []
    for _ in range(6):
        truth = random_poses(world, 8, rng)
        seen = tracker.detect(render_world(world, truth, camera, rng=rng))
        assert sorted(seen) == list(range(8))  # every marker is found
        for robot, pose in seen.items():
            x, y, theta = truth[robot]
            gsd = local_scale(calib, pose.pixel)  # m per pixel at this marker (~4-5 mm)
            side_px = calib.marker_size_m / gsd
            pos_err.append(math.hypot(pose.x - x, pose.y - y))
            head_err.append(abs(wrap(pose.theta - theta)))
            # Tolerances: each corner found within half a pixel. The centre is the mean of four
            # corners, so it is within 0.5 px; an edge whose two ends are each off by 0.5 px
            # turns by at most atan(1 px / side), so the heading is within that.
            pos_bound.append(0.5 * gsd)
            head_bound.append(math.atan(1.0 / side_px))
            # Contour refinement puts corners about half a pixel inside the border (a symmetric
            # shrink: centre and heading do not move), so the side reads ~1 px short.
            assert abs(pose.side_m - calib.marker_size_m) < 2 * gsd
    assert all(e < b for e, b in zip(pos_err, pos_bound)), max(np.array(pos_err) / pos_bound)
    assert all(e < b for e, b in zip(head_err, head_bound)), max(np.array(head_err) / head_bound)
    assert np.median(pos_err) < 0.001  # and typically well under a millimetre


def test_heading_covers_the_full_circle(world, camera, calib):
    tracker = MarkerTracker(calib)
    for theta in np.linspace(-math.pi, math.pi, 12, endpoint=False):
        pose = tracker.detect(render_world(world, np.array([(1.0, 1.2, theta)]), camera))[0]
        assert abs(wrap(pose.theta - theta)) < math.radians(3)


def test_a_hidden_marker_gives_no_pose_for_that_robot(world, camera, calib):
    tracker = MarkerTracker(calib)
    truth = random_poses(world, 3, np.random.default_rng(2))
    seen = tracker.detect(render_world(world, truth, camera, hidden={1}))
    assert sorted(seen) == [0, 2]
    odoms = tracker.odoms(render_world(world, truth, camera, hidden={0, 2}), stamp=4.5)
    assert [(o.robot, o.stamp) for o in odoms] == [(1, 4.5)]
    assert (odoms[0].x, odoms[0].y) == pytest.approx(tuple(truth[1, :2]), abs=0.005)
    assert tracker.stats.sightings == {0: 1, 1: 1, 2: 1}


def test_marker_to_robot_map_and_unknown_markers(world, camera):
    calib = true_calibration(camera, robots={7: 0, 3: 1})
    tracker = MarkerTracker(calib)
    markers = [PlacedMarker(7, 1.0, 1.0, 0.0), PlacedMarker(3, 2.0, 0.6, 1.0), PlacedMarker(0, 0.4, 2.0, 0.0)]
    seen = tracker.detect(render(camera, markers, world=world))
    assert {r: p.marker for r, p in seen.items()} == {0: 7, 1: 3}  # marker 0 is no robot's here
    assert (seen[0].x, seen[0].y) == pytest.approx((1.0, 1.0), abs=0.005)
    assert tracker.stats.unknown == 1


def test_a_robot_seen_twice_is_dropped(world, camera, calib):
    tracker = MarkerTracker(calib)
    markers = [PlacedMarker(2, 1.0, 1.0, 0.0), PlacedMarker(2, 2.0, 0.6, 1.0), PlacedMarker(1, 0.5, 2.0, 0.0)]
    seen = tracker.detect(render(camera, markers, world=world))
    assert sorted(seen) == [1] and tracker.stats.duplicates == 1


def test_heading_offset_is_applied(world, camera):
    tracker = MarkerTracker(true_calibration(camera, heading_offset_deg=90.0))
    pose = tracker.detect(render_world(world, np.array([(1.0, 1.0, 0.2)]), camera))[0]
    assert wrap(pose.theta - (0.2 + math.pi / 2)) == pytest.approx(0.0, abs=math.radians(3))


def test_an_empty_arena_gives_nothing(world, camera, calib):
    assert MarkerTracker(calib).detect(render_world(world, np.zeros((0, 3)), camera)) == {}


@pytest.mark.parametrize(
    "frame, message",
    [
        (np.zeros((960, 1280), np.float32), "uint8"),
        (np.zeros((960, 1280, 2), np.uint8), "shape"),
        (np.zeros((8, 8), np.uint8), "too small"),
        ("frame.png", "numpy array"),
        (np.zeros((480, 640, 3), np.uint8), "calibration is for 1280x960"),
    ],
)
def test_frames_that_are_not_images_raise_frame_error(calib, frame, message):
    with pytest.raises(FrameError, match=message):
        MarkerTracker(calib).detect(frame)


def test_grey_and_bgra_frames_work(world, camera, calib):
    import cv2

    bgr = render_world(world, np.array([(1.0, 1.0, 0.5)]), camera)
    tracker = MarkerTracker(calib)
    assert list(tracker.detect(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))) == [0]
    assert list(tracker.detect(cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA))) == [0]
