"""ArUco detection: markers in a frame -> each robot's floor pose (x, y, theta) -> `Odom`.

`MarkerTracker.detect(frame)` runs OpenCV's `cv2.aruco.ArucoDetector` (corners refined by
fitting the marker's sides) on one frame, maps the four corners of every marker to the floor
with the calibration's homography and reads the pose off them (`hsi.tracker.marker`: the
marker's top edge faces the robot's front). Returned per robot: ``x``, ``y`` in metres, ``theta`` in rad
(counter-clockwise from +x, in ``(-pi, pi]``).

What is dropped, and counted in `DetectionStats`: markers that belong to no robot (reference
markers left on the floor), a robot seen twice in one frame (which one is real is unknowable),
and markers whose measured side differs from the calibrated size by more than
``size_tolerance`` (a false detection, or a marker far off the calibrated plane).
A frame that is not an image raises `FrameError`.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from hsi.geometry import wrap
from hsi.messages import Odom
from hsi.tracker.calibration import Calibration
from hsi.tracker.detect import FrameError, aruco_dictionary, as_grey, detector, raw_markers
from hsi.tracker.marker import pose_from_corners

__all__ = ["DetectionStats", "FrameError", "MarkerPose", "MarkerTracker"]


@dataclass(frozen=True)
class MarkerPose:
    """One robot as the overhead camera saw it."""

    robot: int
    marker: int
    x: float  # m
    y: float  # m
    theta: float  # rad, (-pi, pi], counter-clockwise from +x
    side_m: float  # measured marker side; reads ~1 px short (corners sit ~0.5 px inside the border)
    pixel: tuple[float, float]  # where the marker's centre is in the image (px)

    def odom(self, stamp: float, *, v: float = 0.0, omega: float = 0.0) -> Odom:
        """The `Odom` message for this sighting; ``stamp`` in s on the caller's clock."""
        return Odom(robot=self.robot, stamp=stamp, x=self.x, y=self.y, theta=self.theta, v=v, omega=omega)


@dataclass
class DetectionStats:
    frames: int = 0  # frames searched for markers
    sightings: Counter[int] = field(default_factory=Counter)  # robot -> frames it was seen in
    unknown: int = 0  # markers that are no robot's
    duplicates: int = 0  # robots seen more than once in a frame (all copies dropped)
    rejected: int = 0  # markers of the wrong measured size

    def as_dict(self) -> dict:
        return {"searched": self.frames, "sightings": dict(sorted(self.sightings.items())),
                "unknown": self.unknown, "duplicates": self.duplicates, "rejected": self.rejected}


class MarkerTracker:
    """Detects the robots' markers in frames of one calibrated camera (not thread-safe: one
    caller at a time)."""

    def __init__(self, calib: Calibration, *, size_tolerance: float = 0.25) -> None:
        self.calib = calib
        self.size_tolerance = size_tolerance
        self.stats = DetectionStats()
        self._detector = detector(aruco_dictionary(calib.dictionary))
        self._offset = math.radians(calib.heading_offset_deg)

    def detect(self, frame: np.ndarray) -> dict[int, MarkerPose]:
        """Robot id -> its pose, for every robot whose marker is seen once in ``frame``."""
        grey = as_grey(frame)
        if self.calib.image_size is not None and (grey.shape[1], grey.shape[0]) != tuple(self.calib.image_size):
            w, h = self.calib.image_size
            raise FrameError(f"frame is {grey.shape[1]}x{grey.shape[0]} px, the calibration is for {w}x{h}")
        self.stats.frames += 1
        poses: dict[int, MarkerPose] = {}
        twice: set[int] = set()
        for marker, corners in raw_markers(self._detector, grey):
            robot = self.calib.robot_of(marker)
            if robot is None:
                self.stats.unknown += 1
                continue
            x, y, theta, side = pose_from_corners(self.calib.to_floor(corners))
            if abs(side / self.calib.marker_size_m - 1) > self.size_tolerance:
                self.stats.rejected += 1
                continue
            if robot in poses or robot in twice:
                twice.add(robot)
                continue
            u, v = corners.mean(axis=0)
            poses[robot] = MarkerPose(robot, marker, x, y, wrap(theta + self._offset), side, (float(u), float(v)))
        for robot in twice:
            poses.pop(robot, None)
            self.stats.duplicates += 1
        for robot in poses:
            self.stats.sightings[robot] += 1
        return poses

    def odoms(self, frame: np.ndarray, stamp: float) -> list[Odom]:
        """`Odom` (pose only, v = omega = 0) for every robot seen in ``frame``, by robot id."""
        return [p.odom(stamp) for _, p in sorted(self.detect(frame).items())]
