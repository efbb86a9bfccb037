"""Where the tracker's frames come from: a folder of images, one image, a video file or a camera.

A frame source is an iterator of frames: each item is a BGR uint8 ``(H, W, 3)`` array, or
``None`` for a frame that could not be read (the tracker counts and skips it); the iterator
ends with the recording. `open_source` turns a command-line spec into one:

| spec                 | source                                                   |
|----------------------|----------------------------------------------------------|
| ``0``, ``1``, ...    | camera by index (`cv2.VideoCapture`), never ends by itself |
| a folder             | its image files in name order                             |
| an image file        | that one frame                                           |
| any other file       | a video file, frame by frame                              |

Nothing here waits without a bound: cameras and videos are opened with OpenCV's open and read
timeouts, and a camera that fails ``max_failures`` reads in a row raises `SourceError`.
Reading blocks (disk, USB): the tracker calls ``next`` from a worker thread.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from hsi.config import ConfigError


IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm"})

Frame = np.ndarray | None


class SourceError(ConfigError):
    """A frame source that cannot be opened or has stopped delivering (one-line message)."""


def read_image(path: Path) -> Frame:
    """One image file as BGR, or None when it is missing, truncated or not an image."""
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError:
        return None
    # imdecode (not imread): same decoders, but no path encoding issues, and a corrupt file
    # gives None instead of a half-decoded picture.
    return cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None


def folder_frames(folder: Path) -> Iterator[Frame]:
    """The image files of ``folder`` (by suffix), in name order; listed now, read lazily."""
    files = sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise SourceError(f"{folder}: no image files ({', '.join(sorted(IMAGE_SUFFIXES))})")
    return (read_image(path) for path in files)


def capture_frames(
    target: str | int, *, live: bool, open_timeout_s: float = 5.0, read_timeout_s: float = 2.0, max_failures: int = 30
) -> Iterator[Frame]:
    """Frames of a video file (``live=False``: ends at the first failed read) or a camera
    (``live=True``: a failed read yields None; ``max_failures`` in a row raise `SourceError`).
    Opened now (so a bad target fails here), read lazily."""
    timeouts = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, int(open_timeout_s * 1000),
                cv2.CAP_PROP_READ_TIMEOUT_MSEC, int(read_timeout_s * 1000)]
    what = f"camera {target}" if live else str(target)
    cap = cv2.VideoCapture(target, cv2.CAP_ANY, timeouts)
    if not cap.isOpened():
        cap.release()
        raise SourceError(f"cannot open {what}")
    if live:
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # where supported: the newest frame, not a queued one
    return _read(cap, what, live, max_failures)


def _read(cap: cv2.VideoCapture, what: str, live: bool, max_failures: int) -> Iterator[Frame]:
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


def open_source(spec: str) -> Iterator[Frame]:
    """A frame source from a command-line spec (see the module docstring)."""
    if spec.strip().isdigit():
        return capture_frames(int(spec), live=True)
    path = Path(spec)
    if path.is_dir():
        return folder_frames(path)
    if not path.exists():
        raise SourceError(f"frame source not found: {spec} (a folder, an image, a video or a camera index)")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return iter([read_image(path)])
    return capture_frames(str(path), live=False)
