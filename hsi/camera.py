"""Frames from a camera, a video file or image files: what the operator's eyes and the
overhead tracker both read, opened and read one way, never waiting without a bound.

Cameras and videos are opened with OpenCV's open and read timeouts; a camera whose reads keep
failing raises `SourceError` after ``max_failures`` in a row. Reading blocks (disk, USB): call
``next`` from a worker thread, not from the event loop.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from hsi.config import ConfigError

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm"})


class SourceError(ConfigError):
    """A frame source that cannot be opened or has stopped delivering (one-line message)."""


def read_image(path: str | Path) -> np.ndarray | None:
    """One image file as BGR, or None when it is missing, truncated or not an image."""
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError:
        return None
    # imdecode (not imread): same decoders, but no path encoding issues, and a corrupt file
    # gives None instead of a half-decoded picture.
    return cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None


def open_capture(target: str | int, *, open_timeout_s: float = 5.0, read_timeout_s: float = 2.0) -> cv2.VideoCapture:
    """A camera (an index) or a video file, opened now so a bad target fails here."""
    live = isinstance(target, int)
    # OpenCV's own warnings for a missing camera ("can't open camera by index") are noise next to
    # our one-line error; real errors still show.
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    timeouts = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, int(open_timeout_s * 1000),
                cv2.CAP_PROP_READ_TIMEOUT_MSEC, int(read_timeout_s * 1000)]
    cap = cv2.VideoCapture(target, cv2.CAP_ANY, timeouts)
    if not cap.isOpened():
        cap.release()
        raise SourceError(f"cannot open {'camera ' if live else ''}{target}")
    if live:
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # where supported: the newest frame, not a queued one
    return cap


def read_frames(cap: cv2.VideoCapture, what: str, *, live: bool, max_failures: int = 30) -> Iterator[np.ndarray | None]:
    """Frames of an opened capture. A video ends at its first failed read; a camera yields None
    for a failed read and raises `SourceError` after ``max_failures`` in a row. Releases the
    capture when it ends."""
    try:
        failures = 0
        while True:
            ok, frame = cap.read()
            if ok and frame is not None:
                failures = 0
                yield frame
                continue
            if not live:
                return
            failures += 1
            if failures >= max_failures:
                raise SourceError(f"{what}: no frame in {failures} reads in a row")
            yield None
    finally:
        cap.release()
