"""Colour webcam videos of real photos (rgb-hands), and the gesture events the eyes make of them.

    photos = SetPhotos.of(find_rgb_hands() / "habul")    # one set's photos, by label
    script = color_script(rng, gestures=20)               # holds, unknown shapes between, direct switches
    write_color_video(photos, script, rng, "habul.mp4")   # 640x480, 30 frames/s, mp4 (OpenCV's encoder)
    events, ms = play_video(eyes, "habul.mp4")            # read back, frame i at i / fps through the eyes
    s = score(expected(script), events)                   # hsi.vision.training.bench: missed, wrong, extra, latency

A hold shows one real photo for its seconds, with a small drift: the picture shifted, scaled and
turned a little, each changing slowly from the hold's start to its end (a person holding a
gesture in front of a webcam never holds still). A `UNKNOWN` hold shows a photo of a hand shape
outside our vocabulary (the sets' None letters: D, I, W, Y): it must give no command. A direct
switch cuts from one gesture's photo to the next (the landmarks' track jumps with it). ``"None"``
is a dark frame (the lens covered): no hand at all. Frames are written as they are made and read
back one at a time, so a minute of video holds one frame in memory.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from hsi import GESTURES
from hsi.sources import read_image
from hsi.vision.filter import Detection
from hsi.vision.training.bench import Script
from hsi.vision.training.landmark_data import list_photos
from hsi.vision.training.webcam import UNKNOWN

FPS = 30.0
SIZE = (640, 480)  # (width, height): a webcam's
HANDS = [g for g in GESTURES if g != "None"]


@dataclass(frozen=True)
class Drift:
    """How far a hold's picture moves from its start to its end (and where it starts, at most)."""

    shift: float = 0.03  # of the frame's width, where the hold starts (either way)
    move: float = 0.02  # of the frame's width, from the start to the end of the hold
    scale: tuple[float, float] = (1.0, 1.08)  # where it starts (never below 1: no border shows)
    grow: float = 0.03  # scale change over the hold, either way
    angle_deg: float = 4.0  # where it starts, either way
    turn_deg: float = 3.0  # over the hold, either way


class SetPhotos:
    """One set's photos by label (`UNKNOWN`: its None letters), each drawn without repeats until
    its label's photos run out."""

    def __init__(self, by_label: dict[str, list[Path]], name: str) -> None:
        self.by_label, self.name = by_label, name
        self._left: dict[str, list[Path]] = {}

    @classmethod
    def of(cls, root: str | Path) -> SetPhotos:
        by: dict[str, list[Path]] = {}
        for ph in list_photos(root):
            by.setdefault(UNKNOWN if ph.label == "None" else ph.label, []).append(ph.path)
        missing = [g for g in HANDS + [UNKNOWN] if g not in by]
        if missing:
            raise ValueError(f"{root}: no photos of {', '.join(missing)}")
        return cls(by, Path(root).name)

    def draw(self, label: str, rng: np.random.Generator) -> np.ndarray:
        """A photo of ``label`` as a webcam frame (BGR, `SIZE`)."""
        left = self._left.get(label) or list(rng.permutation(self.by_label[label]))
        path, self._left[label] = left[0], left[1:]
        img = read_image(path)
        img = img if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        return cv2.resize(img, SIZE, interpolation=cv2.INTER_AREA) if img.shape[1::-1] != SIZE else img


def color_script(rng: np.random.Generator, *, gestures: int = 20, unknown: float = 0.4,
                 hold: tuple[float, float] = (0.8, 1.5), fps: float = FPS) -> Script:
    """``gestures`` holds of our gestures (no gesture twice in a row), each followed by an
    `UNKNOWN` hold with probability ``unknown`` (else a direct switch to the next); an unknown
    hold first and last. Every hold lasts ``hold`` seconds (uniform), a whole number of frames at
    ``fps`` (so the script's times are the video's)."""
    secs = lambda: round(float(rng.uniform(*hold)) * fps) / fps  # noqa: E731
    script: Script = [(UNKNOWN, secs())]
    last = None
    for k in range(gestures):
        g = str(rng.choice([h for h in HANDS if h != last]))
        script.append((g, secs()))
        last = g
        if k < gestures - 1 and rng.random() < unknown:
            script.append((UNKNOWN, secs()))
    script.append((UNKNOWN, secs()))
    return script


def _pose(rng: np.random.Generator, d: Drift) -> tuple[np.ndarray, np.ndarray]:
    """A hold's (start, end) of (dx, dy as fractions of the width, scale, angle in degrees)."""
    start = np.array([rng.uniform(-d.shift, d.shift), rng.uniform(-d.shift, d.shift), rng.uniform(*d.scale),
                      rng.uniform(-d.angle_deg, d.angle_deg)])
    step = np.array([rng.uniform(-d.move, d.move), rng.uniform(-d.move, d.move), rng.uniform(-d.grow, d.grow),
                     rng.uniform(-d.turn_deg, d.turn_deg)])
    end = start + step
    end[2] = max(1.0, end[2])
    return start, end


def drifted(photo: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``photo`` shifted, scaled and turned about its centre by ``pose`` (dx, dy, scale, angle)."""
    w, h = SIZE
    m = cv2.getRotationMatrix2D((w / 2, h / 2), float(pose[3]), float(pose[2]))
    m[:, 2] += (pose[0] * w, pose[1] * w)
    return cv2.warpAffine(photo, m, SIZE, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)


def frames_of(photos: SetPhotos, script: Script, rng: np.random.Generator, *, fps: float = FPS,
              drift: Drift = Drift()) -> Iterator[np.ndarray]:
    """The script's frames, one at a time (see the module docstring). Each hold must last a whole
    number of frames, or the video would drift from the script's times."""
    for label, secs in script:
        n = round(secs * fps)
        if n < 1 or abs(n - secs * fps) > 1e-6:
            raise ValueError(f"a hold of {secs} s is not a whole number of frames at {fps} frames/s")
        if label == "None":
            dark = np.clip(rng.normal(12, 3, (SIZE[1], SIZE[0], 3)), 0, 255).astype(np.uint8)
            for _ in range(n):
                yield dark
            continue
        photo = photos.draw(label, rng)
        start, end = _pose(rng, drift)
        for i in range(n):
            u = i / max(1, n - 1)
            yield drifted(photo, start + u * (end - start))


def write_color_video(photos: SetPhotos, script: Script, rng: np.random.Generator, path: str | Path, *,
                      fps: float = FPS, drift: Drift = Drift()) -> Path:
    """The script as an mp4 file (MPEG-4 Part 2, OpenCV's own encoder), frames written as made."""
    path = Path(path)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, SIZE)
    if not writer.isOpened():
        raise RuntimeError(f"cannot write {path}: OpenCV has no mp4v encoder here")
    try:
        for f in frames_of(photos, script, rng, fps=fps, drift=drift):
            writer.write(f)
    finally:
        writer.release()
    return path


def read_frames(path: str | Path) -> Iterator[np.ndarray]:
    """A video's frames, read back one at a time."""
    cap = cv2.VideoCapture(str(path))
    try:
        while True:
            ok, f = cap.read()
            if not ok:
                return
            yield f
    finally:
        cap.release()


def play_video(eyes, path: str | Path, fps: float = FPS) -> tuple[list[Detection], list[float]]:
    """Every frame of the video through ``eyes`` (`hsi.vision.eyes.FrameEyes`), frame i taken at
    i / fps: (the events, the milliseconds each frame took)."""
    events: list[Detection] = []
    ms: list[float] = []
    for i, frame in enumerate(read_frames(path)):
        t0 = time.perf_counter()
        events += eyes.see_frame(frame, i / fps)
        ms.append(1000 * (time.perf_counter() - t0))
    return events, ms
