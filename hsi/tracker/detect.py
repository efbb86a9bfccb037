"""Raw ArUco detection: a frame -> the pixel corners of every marker in it (OpenCV's
`cv2.aruco.ArucoDetector`, corners refined by fitting the marker's sides). Used by the tracker
(`hsi.tracker.aruco`) and by calibration from reference markers (`hsi.tracker.calibration`).
"""

from __future__ import annotations

from collections import Counter

import cv2
import numpy as np


class FrameError(ValueError):
    """A frame that cannot be searched for markers (empty, wrong shape, dtype or size)."""


def aruco_dictionary(name: str) -> "cv2.aruco.Dictionary":
    """An OpenCV predefined ArUco dictionary by name, e.g. ``DICT_4X4_50``."""
    code = getattr(cv2.aruco, name, None) if name.startswith("DICT_") else None
    if not isinstance(code, int):
        raise ValueError(f"unknown ArUco dictionary {name!r} (e.g. DICT_4X4_50)")
    return cv2.aruco.getPredefinedDictionary(code)


def detector(dictionary: "cv2.aruco.Dictionary") -> "cv2.aruco.ArucoDetector":
    params = cv2.aruco.DetectorParameters()
    # Contour refinement fits a line to each side of the marker and intersects them. Measured on
    # rendered 1280x960 frames with 27-45 px markers (scripts/bench_tracker.py): median position
    # error 0.2 mm vs 0.45 (SUBPIX) and 1.0 (NONE), the worst heading 1.6 deg vs 2.3 and 3.3, at
    # the same cost. Its corners sit about half a pixel inside the black border, so a marker's
    # side reads ~1 px short; that shrink is symmetric and moves neither centre nor heading.
    # (Straight synthetic edges flatter line fitting; a real lens must be undistorted first in
    # any case, see docs/tracking.md.)
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
    return cv2.aruco.ArucoDetector(dictionary, params)


def as_grey(frame: object) -> np.ndarray:
    """A uint8 ``(H, W)`` view of a grey, BGR or BGRA uint8 frame; `FrameError` otherwise."""
    if not isinstance(frame, np.ndarray):
        raise FrameError(f"a frame is a numpy array, got {type(frame).__name__}")
    if frame.dtype != np.uint8:
        raise FrameError(f"a frame is uint8, got {frame.dtype}")
    if frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[:, :, 0]
    if frame.ndim == 2:
        grey = frame
    elif frame.ndim == 3 and frame.shape[2] in (3, 4):
        grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY if frame.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    else:
        raise FrameError(f"a frame is (H, W) or (H, W, 3), got shape {frame.shape}")
    if min(grey.shape) < 16:
        raise FrameError(f"frame of {grey.shape[1]}x{grey.shape[0]} px is too small")
    return grey


def raw_markers(det: "cv2.aruco.ArucoDetector", grey: np.ndarray) -> list[tuple[int, np.ndarray]]:
    corners, ids, _rejected = det.detectMarkers(grey)
    if ids is None:
        return []
    return [(int(i), c.reshape(4, 2).astype(np.float64)) for i, c in zip(ids.ravel(), corners)]


def detect_corners(frame: np.ndarray, dictionary: "cv2.aruco.Dictionary") -> dict[int, np.ndarray]:
    """Marker id -> ``(4, 2)`` pixel corners (TL, TR, BR, BL) of every marker seen exactly once."""
    found = raw_markers(detector(dictionary), as_grey(frame))
    count = Counter(i for i, _ in found)
    return {i: c for i, c in found if count[i] == 1}
