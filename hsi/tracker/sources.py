"""Where the tracker's frames come from: a folder of images, one image, a video file or a camera.

A frame source is an iterator of frames: each item is a BGR uint8 ``(H, W, 3)`` array, or
``None`` for a frame that could not be read (the tracker counts and skips it); the iterator
ends with the recording. `open_source` turns a command-line spec into one:

| spec                 | source                                                   |
|----------------------|----------------------------------------------------------|
| ``0``, ``camera:0``  | camera by index (`cv2.VideoCapture`), never ends by itself |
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

import numpy as np

from hsi.camera import IMAGE_SUFFIXES, SourceError, open_capture, read_frames, read_image

Frame = np.ndarray | None

__all__ = ["Frame", "SourceError", "capture_frames", "folder_frames", "open_source", "read_image"]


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
    cap = open_capture(target, open_timeout_s=open_timeout_s, read_timeout_s=read_timeout_s)
    return read_frames(cap, f"camera {target}" if live else str(target), live=live, max_failures=max_failures)


def open_source(spec: str) -> Iterator[Frame]:
    """A frame source from a command-line spec (see the module docstring). The operator's
    spelling works too: ``camera:N``, ``video:FILE``, ``folder:DIR``, ``image:FILE``."""
    kind, sep, arg = spec.partition(":")
    if sep and kind in ("camera", "video", "folder", "image"):
        if kind == "camera" and not arg.strip().isdigit():
            raise SourceError(f"bad camera index {arg!r} in {spec!r} (camera:0, camera:1, ...)")
        if kind != "camera" and not Path(arg).exists():
            raise SourceError(f"frame source not found: {arg}")
        spec = arg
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
