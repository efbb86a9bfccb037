"""Every frame source behind one spelling and one frame type: what the operator's eyes, the
overhead tracker and `hsi adapt` read.

    with open_source("camera:0") as src:      # video:FILE, folder:DIR, image:FILE, render[:Fist,C:2,...]
        for frame in src:                      # Frame(image, t, label, name)
            if frame.image is None: ...        # a camera hiccup or an unreadable file: skip and count it

| spec                         | source                                                            |
|------------------------------|-------------------------------------------------------------------|
| ``camera:N`` (or ``N``)      | camera by index; never ends by itself; ``t`` is the capture clock |
| ``video:FILE``               | a video file, frame by frame; ``t`` = index / the file's fps      |
| ``folder:DIR`` (or ``DIR``)  | every image under DIR (recursive, sorted), labelled by subfolder or file prefix |
| ``image:FILE``               | one image (a bare image path too)                                 |
| ``render[:G[:s],...]``       | rendered silhouettes of a scripted hand, labelled                 |

A bare path that is neither a folder nor an image is a video. A bad spec, a missing file or a
camera that does not open raises `SourceError` (one line) when the source is opened. Nothing waits
without a bound: cameras and videos are opened with OpenCV's open and read timeouts, and a
camera whose reads keep failing raises `SourceError` after ``max_failures`` in a row. Reading
blocks (disk, USB): iterate from a worker thread, not from the event loop.
"""

from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Protocol

import cv2
import numpy as np

from hsi import GESTURES
from hsi.config import ConfigError

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm"})

# dataset file prefixes and folder names (lower case) -> label
_ALIASES = {
    "c": "C", "fist": "Fist", "l": "L", "ok": "Ok", "okay": "Ok", "palm": "Palm", "peace": "Peace",
    "none": "None", "nothing": "None", "blank": "None",
}
_NAME = re.compile(r"^(?P<prefix>[A-Za-z]+)[_\-]?(?P<frame>\d+)$")


class SourceError(ConfigError):
    """A frame source that cannot be opened or has stopped delivering (one-line message)."""


@dataclass(frozen=True)
class Frame:
    image: np.ndarray | None  # (H, W) or (H, W, 3) uint8; None: this frame could not be read
    t: float  # s since the source started
    label: str | None = None  # ground truth where the source knows it (folder, renderer)
    name: str | None = None  # the file, for a folder or image source


class FrameSource(Protocol):
    fps: float
    is_camera: bool  # a live camera (not paced by the reader, never ends by itself)

    def __iter__(self) -> Iterator[Frame]: ...

    def peek(self) -> np.ndarray | None:
        """The source's first picture, read without consuming it (None for a camera, whose next
        frame is gone once read, and for a source with no readable picture)."""
        ...

    def close(self) -> None: ...


# -- image files and their labels ------------------------------------------------------------
def label_of(name: str) -> str | None:
    """'okay', 'Ok', 'palm' ... -> project label, or None if the name is no label."""
    return _ALIASES.get(name.strip().lower())


def frame_number(path: Path) -> int | None:
    """The frame number in a dataset file name (``fist_012.jpg`` -> 12), or None."""
    m = _NAME.match(path.stem)
    return int(m.group("frame")) if m else None


def label_from_path(path: Path, root: Path | None = None) -> str | None:
    """Label of an image from its parent folder names (nearest first) or its file-name prefix."""
    parents = path.parent.relative_to(root).parts if root is not None and path.is_relative_to(root) else path.parent.parts[-1:]
    for part in reversed(parents):
        if (lab := label_of(part)) is not None:
            return lab
    m = _NAME.match(path.stem)
    return label_of(m.group("prefix")) if m else label_of(path.stem.split("_")[0])


def iter_images(root: Path) -> list[Path]:
    """Every image file under `root`, recursively, in sorted order."""
    return sorted(p for p in Path(root).rglob("*") if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def read_image(path: str | Path) -> np.ndarray:
    """An image file as uint8, greyscale or BGR as stored; `SourceError` (one line) when it is
    missing, truncated or not an image."""
    path = Path(path)
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError:
        raise SourceError(f"{path}: no such file") from None
    # imdecode (not imread): same decoders, no path-encoding issues, and a corrupt file gives
    # None instead of a half-decoded picture.
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise SourceError(f"{path}: not a readable image")
    if img.dtype != np.uint8:  # 16-bit PNG and the like
        img = cv2.convertScaleAbs(img, alpha=255.0 / max(1.0, float(img.max())))
    return img


COLOUR_LEVELS = 10
"""Grey levels (0..255) by which a tenth of a picture's pixels must spread between their colour
channels for it to be in colour: a greyscale picture through JPEG or an mp4 codec spreads by 3 at
most there, the colour photos of rooms here (rgb-hands) by 20 or more."""


def is_colour(img: np.ndarray) -> bool:
    """Whether a (H, W) or (H, W, 3) uint8 picture is in colour (a greyscale one stored as BGR is not)."""
    if img.ndim != 3 or img.shape[2] < 3:
        return False
    small = img[::4, ::4, :3]  # (a quarter of the rows and columns is plenty)
    spread = small.max(axis=2).astype(np.int16) - small.min(axis=2)
    return float(np.percentile(spread, 90)) > COLOUR_LEVELS


# -- the sources -----------------------------------------------------------------------------
class _Source:
    fps: float = 30.0
    is_camera = False

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        pass


class CaptureSource(_Source):
    """A camera index or a video file, opened now (a bad target fails here), read with bounded
    waits. A video ends at its first failed read; a camera yields a frame with ``image=None``
    for a failed read and raises `SourceError` after ``max_failures`` in a row."""

    def __init__(self, target: int | str, *, width: int | None = None, height: int | None = None,
                 open_timeout_s: float = 5.0, read_timeout_s: float = 2.0, max_failures: int = 30) -> None:
        self.is_camera = isinstance(target, int)
        if not self.is_camera and not Path(target).is_file():
            raise SourceError(f"video file not found: {target}")
        self._what = f"camera {target}" if self.is_camera else f"video {target}"
        # OpenCV's own warnings for a missing camera ("can't open camera by index") are noise next
        # to our one-line error; real errors still show.
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # FFmpeg's own ("moov atom not found"): quiet, read at the first open
        timeouts = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, int(open_timeout_s * 1000),
                    cv2.CAP_PROP_READ_TIMEOUT_MSEC, int(read_timeout_s * 1000)]
        self._cap = cv2.VideoCapture(target, cv2.CAP_ANY, timeouts)
        if not self._cap.isOpened():
            self._cap.release()
            raise SourceError(f"cannot open {self._what}")
        if self.is_camera:
            self._cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # where supported: the newest frame, not a queued one
        if width:
            self._cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height:
            self._cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if 0 < fps < 1000 else 30.0
        self.max_failures = max_failures
        self._target, self._timeouts = target, timeouts

    def peek(self) -> np.ndarray | None:
        """A video's first frame, through a capture of its own; None for a camera."""
        if self.is_camera:
            return None
        cap = cv2.VideoCapture(self._target, cv2.CAP_ANY, self._timeouts)
        try:
            ok, img = cap.read()
            return img if ok else None
        finally:
            cap.release()

    def __iter__(self) -> Iterator[Frame]:
        t0, n, failures = time.monotonic(), 0, 0
        try:
            while True:
                ok, img = self._cap.read()
                t = time.monotonic() - t0 if self.is_camera else n / self.fps
                if ok and img is not None:
                    failures = 0
                    yield Frame(img, t)
                    n += 1
                    continue
                if not self.is_camera:
                    return
                failures += 1
                if failures >= self.max_failures:
                    raise SourceError(f"{self._what}: no frame in {failures} reads in a row")
                yield Frame(None, t)
        finally:
            self._cap.release()

    def close(self) -> None:
        self._cap.release()


class FolderSource(_Source):
    """Every image under a folder (recursive, sorted), listed now and read lazily; each labelled
    by its subfolder or file-name prefix. An unreadable file is a frame with ``image=None``."""

    def __init__(self, root: str | Path, *, fps: float = 30.0, loop: bool = False) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise SourceError(f"not a folder: {self.root}")
        self.paths = iter_images(self.root)
        if not self.paths:
            raise SourceError(f"no images under {self.root} ({', '.join(sorted(IMAGE_SUFFIXES))})")
        self.fps, self.loop = fps, loop

    def __iter__(self) -> Iterator[Frame]:
        n = 0
        while True:
            for p in self.paths:
                try:
                    img = read_image(p)
                except SourceError:
                    img = None
                yield Frame(img, n / self.fps, label_from_path(p, self.root), str(p))
                n += 1
            if not self.loop:
                return

    def peek(self) -> np.ndarray | None:
        """The first image that reads."""
        for p in self.paths:
            try:
                return read_image(p)
            except SourceError:
                continue
        return None


class ImageSource(_Source):
    """One image file, read now (an unreadable file fails here): a single frame."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise SourceError(f"image file not found: {self.path}")
        self.image = read_image(self.path)

    def __iter__(self) -> Iterator[Frame]:
        yield Frame(self.image, 0.0, label_from_path(self.path), str(self.path))

    def peek(self) -> np.ndarray:
        return self.image


class RenderSource(_Source):
    """Rendered silhouettes of a scripted hand: each (label, seconds) of `script` in turn.

    ``hand(seed)`` makes the renderer (anything with ``frame(label, t) -> image``: the vision
    side's `hsi.vision.render.HandRenderer`, which the caller passes: sources import no vision)."""

    def __init__(self, script: list[tuple[str, float]], *, hand: Callable[[int], object], fps: float = 30.0,
                 seed: int = 0) -> None:
        for lab, _ in script:
            if lab not in GESTURES:
                raise SourceError(f"unknown gesture {lab!r} in render script; expected one of {GESTURES}")
        self.script, self.fps, self._hand = script, fps, hand(seed)
        self._new_hand = lambda: hand(seed)

    def __iter__(self) -> Iterator[Frame]:
        n, t_end = 0, 0.0
        for lab, dur in self.script:
            t_end += dur
            while n / self.fps < t_end - 1e-9:
                t = n / self.fps
                yield Frame(self._hand.frame(lab, t), t, lab)
                n += 1

    def peek(self) -> np.ndarray | None:
        """The first frame, drawn by a renderer of its own (a renderer keeps state from frame to frame)."""
        return self._new_hand().frame(self.script[0][0], 0.0) if self.script else None


def render_script(arg: str) -> list[tuple[str, float]]:
    """'Fist,C,Palm' or 'Fist:1.5,None:0.5' -> [(label, seconds), ...] (1 s each by default);
    '' -> every gesture once, between half-second gaps."""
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


KINDS = ("camera", "video", "folder", "image", "render")


def open_source(spec: str, *, fps: float = 30.0, seed: int = 0, hand: Callable[[int], object] | None = None) -> FrameSource:
    """A frame source from its spelling (see the module docstring); ``fps`` paces folders and the
    renderer, ``seed`` seeds the renderer, ``hand`` makes it (`RenderSource`; a ``render`` spec
    without one is a `SourceError`)."""
    kind, sep, arg = spec.partition(":")
    if not sep or kind not in KINDS:
        if sep and not Path(spec).exists() and re.fullmatch(r"[a-z]+", kind):
            raise SourceError(f"unknown source kind {kind!r} in {spec!r}: use {', '.join(KINDS)}")
        kind, arg = _bare(spec)
    if kind == "camera":
        if not arg.strip().isdigit():
            raise SourceError(f"bad camera index {arg!r} in {spec!r} (camera:0, camera:1, ...)")
        return CaptureSource(int(arg), width=640, height=480)
    if kind == "render":
        script = render_script(arg)
        if hand is None:
            raise SourceError(f"{spec!r}: a rendered hand needs a renderer (hand=hsi.vision.render.HandRenderer)")
        return RenderSource(script, hand=hand, fps=fps, seed=seed)
    if not arg:
        example = {"video": "hand.mp4", "folder": "frames/", "image": "frame.png"}[kind]
        raise SourceError(f"{kind}: needs a path, e.g. {kind}:{example}")
    if kind == "folder":
        return FolderSource(arg, fps=fps)
    if kind == "image":
        return ImageSource(arg)
    return CaptureSource(arg)


def _bare(spec: str) -> tuple[str, str]:
    """A spec without a kind: a camera index, a folder, an image, a video file or ``render``."""
    if spec.strip().isdigit():
        return "camera", spec
    if spec == "render":
        return "render", ""
    path = Path(spec)
    if path.is_dir():
        return "folder", spec
    if path.is_file():
        return ("image" if path.suffix.lower() in IMAGE_SUFFIXES else "video"), spec
    raise SourceError(f"bad source {spec!r}: not a file or folder; use camera:N, video:FILE, folder:DIR, "
                      "image:FILE or render[:G1,G2,...]")
