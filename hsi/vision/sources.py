"""Frame sources behind one interface: camera, video file, folder of images, renderer.

    with open_source("camera:0") as src:      # also "video:FILE", "folder:DIR", "render[:Fist,C,...]"
        for frame in src:                      # Frame(image, t, label)
            ...

A spec string names the source; `open_source` raises `SourceError` (one line) on a bad spec, a
missing file or a camera that does not open. Times `t` are seconds from the source's start: the
capture clock for a camera, frame index / fps for the others.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Protocol

import numpy as np

from hsi import GESTURES
from hsi.camera import SourceError, open_capture, read_frames  # one error for every frame source
from hsi.vision.dataset import iter_images, label_from_path, read_image, label_of


@dataclass(frozen=True)
class Frame:
    image: np.ndarray  # (H, W) or (H, W, 3) uint8
    t: float  # seconds since the source started
    label: str | None = None  # ground truth when the source knows it (folder, renderer)
    name: str | None = None  # file name for a folder source


class FrameSource(Protocol):
    fps: float

    def __iter__(self) -> Iterator[Frame]: ...

    def close(self) -> None: ...


class _Closing:
    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        pass


class CaptureSource(_Closing):
    """A camera index or a video file (opened and read by `hsi.camera`, with bounded waits)."""

    def __init__(self, target: int | str, *, width: int | None = None, height: int | None = None,
                 max_frames: int | None = None) -> None:
        import cv2

        self.is_camera = isinstance(target, int)
        if not self.is_camera and not Path(target).is_file():
            raise SourceError(f"video file not found: {target}")
        self._what = f"camera {target}" if self.is_camera else f"video {target}"
        self._cap = open_capture(target)
        if width:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height:
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if 0 < fps < 1000 else 30.0
        self.max_frames = max_frames

    def __iter__(self) -> Iterator[Frame]:
        t0 = time.monotonic()
        n = 0
        for img in read_frames(self._cap, self._what, live=self.is_camera):
            if self.max_frames is not None and n >= self.max_frames:
                return
            if img is None:  # a camera hiccup: the next read may work
                continue
            t = time.monotonic() - t0 if self.is_camera else n / self.fps
            yield Frame(img, t)
            n += 1

    def close(self) -> None:
        self._cap.release()


class FolderSource(_Closing):
    """Every image under a folder (recursive, sorted); label from subfolder name or file prefix."""

    def __init__(self, root: str | Path, *, fps: float = 30.0, loop: bool = False) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise SourceError(f"not a folder: {self.root}")
        self.paths = iter_images(self.root)
        if not self.paths:
            raise SourceError(f"no images under {self.root}")
        self.fps, self.loop = fps, loop

    def __iter__(self) -> Iterator[Frame]:
        n = 0
        while True:
            for p in self.paths:
                try:
                    img = read_image(p)
                except ValueError:
                    continue  # an unreadable file in a folder is skipped, not fatal
                yield Frame(img, n / self.fps, label_from_path(p, self.root), str(p))
                n += 1
            if not self.loop:
                return


class RenderSource(_Closing):
    """Rendered silhouettes of a scripted hand: each (label, seconds) of `script` in turn."""

    def __init__(self, script: list[tuple[str, float]], *, fps: float = 30.0, seed: int = 0) -> None:
        from hsi.vision.render import Hand

        for lab, _ in script:
            if lab not in GESTURES:
                raise SourceError(f"unknown gesture {lab!r} in render script; expected one of {GESTURES}")
        self.script, self.fps, self._hand = script, fps, Hand(seed)

    def __iter__(self) -> Iterator[Frame]:
        n = 0
        t_end = 0.0
        for lab, dur in self.script:
            t_end += dur
            while n / self.fps < t_end - 1e-9:
                t = n / self.fps
                yield Frame(self._hand.frame(lab, t), t, lab)
                n += 1


def _render_script(arg: str) -> list[tuple[str, float]]:
    """'Fist,C,Palm' or 'Fist:1.5,None:0.5' -> [(label, seconds), ...] (1 s each by default;
    a None gap of 0.5 s before each gesture when none is given)."""
    if not arg:
        return [("None", 0.5)] + [(g, 1.0) for g in GESTURES[:-1]] + [("None", 0.5)]
    out = []
    for part in arg.split(","):
        name, _, secs = part.partition(":")
        lab = label_of(name)
        if lab is None:
            raise SourceError(f"unknown gesture {name!r} in render script; expected one of {GESTURES}")
        try:
            out.append((lab, float(secs) if secs else 1.0))
        except ValueError:
            raise SourceError(f"bad duration {secs!r} for {name} in render script (seconds expected)") from None
    return out


def open_source(spec: str, *, fps: float = 30.0, seed: int = 0) -> FrameSource:
    """`camera:N`, `video:FILE`, `folder:DIR`, `render` or `render:Fist,C:2,...`; a bare integer is
    a camera, a bare existing path a folder or video."""
    kind, sep, arg = spec.partition(":")
    if not sep:
        if spec.isdigit():
            kind, arg = "camera", spec
        elif Path(spec).is_dir():
            kind, arg = "folder", spec
        elif Path(spec).is_file():
            kind, arg = "video", spec
        elif spec == "render":
            kind, arg = "render", ""
        else:
            raise SourceError(f"bad source {spec!r}: use camera:N, video:FILE, folder:DIR or render[:G1,G2,...]")
    if kind == "camera":
        if not arg.isdigit():
            raise SourceError(f"bad camera index {arg!r} in {spec!r} (camera:0, camera:1, ...)")
        return CaptureSource(int(arg), width=640, height=480)
    if kind == "video":
        if not arg:
            raise SourceError("video: needs a file, e.g. video:hand.mp4")
        return CaptureSource(arg)
    if kind == "folder":
        if not arg:
            raise SourceError("folder: needs a directory, e.g. folder:frames/")
        return FolderSource(arg, fps=fps)
    if kind == "render":
        return RenderSource(_render_script(arg), fps=fps, seed=seed)
    raise SourceError(f"unknown source kind {kind!r} in {spec!r}: use camera, video, folder or render")
