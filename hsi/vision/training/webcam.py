"""Real held-out hands shown as a webcam delivers them, and what the eyes make of the video.

    frame = place(mask, Placement(...))          # one silhouette in a 640x480 camera frame
    video = make_video(person, script, rng)      # a script of (gesture, seconds) as frames
    frames = mp4_round_trip(video.frames)        # through the mp4 codec and back
    events = filtered(predictions(classifier, frames))   # what the live pipeline emits
    bench_person(classifier, person)             # every ordered pair and chains: missed, wrong, extra, latency

A placement puts a dataset mask (any pipeline's: its arm leaves through the edge it touches
most, or it is cut at the wrist) into a 4:3 frame: the hand `height` of the frame's height (a
fifth to all of it), anywhere, tilted up to `angle` degrees, and either with the arm running off
the frame (the arm continued straight from where the mask cuts it) or ending mid-frame at a
sleeve `sleeve` hand widths below the wrist. A hold of a gesture plays consecutive held-out
frames of that class (forwards, then backwards: a person holding still) with the placement
drifting a little; a gap is an empty frame; a direct switch cuts from one gesture to the next.

The scoring is `hsi.vision.training.bench.score`: each shown gesture must give exactly one event
of its label while it is shown (else it is missed); every other event is wrong (another label
while a gesture is shown) or extra (a second one, or one while no hand is shown).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field, replace
from itertools import permutations
from pathlib import Path

import cv2
import numpy as np

from hsi.sources import read_image
from hsi.vision.dataset import Sample
from hsi.vision.training.bench import Score, Script, score
from hsi.vision.training.framing import SIZE, Placement, binary, place, random_placement
from hsi.vision.training.people import PersonSet

FPS = 30.0
UNKNOWN = "unknown"  # a script label: the person's hand showing a gesture outside our vocabulary (no command)


def _drift(p: Placement, rng: np.random.Generator, i: int, n: int) -> Placement:
    """The hand moves a little while it is held."""
    u = i / max(1, n - 1) - 0.5
    return replace(p, cx=p.cx + 0.02 * u * rng.choice([-1, 1]), cy=p.cy + 0.015 * u, angle=p.angle + 3.0 * u)


@dataclass
class Video:
    """Frames at `fps` with the script they show (`label`, seconds) and each frame's label."""

    script: Script
    frames: list[np.ndarray]
    shown: list[str]
    fps: float = FPS
    notes: list[str] = field(default_factory=list)


class Frames:
    """One person's held-out frames by label, read once; a hold plays a contiguous run."""

    def __init__(self, samples: list[Sample]) -> None:
        by: dict[str, list[Sample]] = {}
        for s in samples:
            by.setdefault(s.label, []).append(s)
        self.by_label = {g: sorted(v, key=lambda s: (str(s.path.parent), s.frame)) for g, v in by.items()}
        self._cache: dict[Path, np.ndarray] = {}

    def labels(self) -> list[str]:
        return sorted(self.by_label)

    def run(self, label: str, n: int, rng: np.random.Generator) -> list[np.ndarray]:
        """`n` consecutive frames of `label` from a random start, played back and forth."""
        items = self.by_label[label]
        length = min(len(items), max(8, n // 2))
        start = int(rng.integers(0, len(items) - length + 1))
        cycle = list(range(length)) + list(range(length - 2, 0, -1))
        return [self._read(items[start + cycle[i % len(cycle)]].path) for i in range(n)]

    def _read(self, p: Path) -> np.ndarray:
        if p not in self._cache:
            self._cache[p] = binary(read_image(p))
        return self._cache[p]


def make_video(frames: Frames, script: Script, rng: np.random.Generator, *, fps: float = FPS,
               size: tuple[int, int] = SIZE, **placement_kw) -> Video:
    """`script` of (label, seconds) as camera frames: holds of real frames, black gaps."""
    out, shown = [], []
    for label, secs in script:
        n = max(1, round(secs * fps))
        if label == "None":
            out += [np.zeros(size, np.uint8)] * n
        else:
            p = random_placement(rng, **placement_kw)
            run = frames.run("None" if label == UNKNOWN else label, n, rng)
            out += [place(m, _drift(p, rng, i, n), size) for i, m in enumerate(run)]
        shown += [label] * n
    return Video(script, out, shown, fps)


def expected(script: Script) -> Script:
    """The script as the events should follow it: an unknown gesture must give no command."""
    return [("None" if g == UNKNOWN else g, secs) for g, secs in script]


def write_mp4(frames: list[np.ndarray], path: str | Path, fps: float = FPS) -> Path:
    """Frames (H, W) or (H, W, 3) uint8 -> an mp4 file (MPEG-4 Part 2, OpenCV's own encoder)."""
    path = Path(path)
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    if not writer.isOpened():
        raise RuntimeError(f"cannot write {path}: OpenCV has no mp4v encoder here")
    try:
        for f in frames:
            writer.write(f if f.ndim == 3 else cv2.cvtColor(f, cv2.COLOR_GRAY2BGR))
    finally:
        writer.release()
    return path


def read_video(path: str | Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    out = []
    try:
        while True:
            ok, f = cap.read()
            if not ok:
                break
            out.append(f)
    finally:
        cap.release()
    return out


def mp4_round_trip(frames: list[np.ndarray], fps: float = FPS) -> list[np.ndarray]:
    """Frames through the mp4 codec and back, as a camera recording would deliver them."""
    with tempfile.TemporaryDirectory() as d:
        return read_video(write_mp4(frames, Path(d) / "v.mp4", fps))


def predictions(classifier, frames: list[np.ndarray]) -> list[tuple[str, float, bool]]:
    """(gesture after the reject rule, confidence, abstained) of every frame, batched."""
    from hsi.vision.filter import ABSTAIN_REASONS

    return [(p.gesture, p.confidence, p.reason in ABSTAIN_REASONS) for i in range(0, len(frames), 64)
            for p in classifier.predict_batch(frames[i : i + 64])]


def filtered(preds: list[tuple[str, float, bool]], fps: float = FPS, filter_cfg=None) -> list:
    """The events the temporal filter emits on per-frame predictions (frame i at i / fps)."""
    from hsi.vision.config import FilterConfig
    from hsi.vision.filter import GestureFilter

    f = GestureFilter(filter_cfg or FilterConfig())
    return [d for i, (g, c, a) in enumerate(preds) if (d := f.update(g, c, i / fps, abstain=a)) is not None]


def pair_scripts(classes: list[str], rng: np.random.Generator) -> list[Script]:
    """Every ordered pair A -> B of `classes`: with a gap between them half of the time, a direct
    switch otherwise; holds of 0.8..1.5 s, gaps of 0.3..0.6 s."""
    hold = lambda: float(rng.uniform(0.8, 1.5))  # noqa: E731
    gap = lambda: float(rng.uniform(0.3, 0.6))  # noqa: E731
    out = []
    for i, (a, b) in enumerate(permutations(classes, 2)):
        middle = [(a, hold()), ("None", gap()), (b, hold())] if i % 2 == 0 else [(a, hold()), (b, hold())]
        out.append([("None", gap())] + middle + [("None", gap())])
    return out


def chain_scripts(classes: list[str], rng: np.random.Generator, n: int = 3, length: int = 9,
                  unknown: bool = False) -> list[Script]:
    """`n` longer chains: the paper's testbed plans where the set has their gestures, else random
    sequences without immediate repeats; gaps and direct switches mixed; with `unknown`, a hand
    showing a gesture outside our vocabulary after about one gesture in three."""
    plans = [["Peace", "Palm", "Fist", "C", "Peace", "Palm", "Fist", "L", "Peace"],
             ["Palm", "Fist", "C", "Fist", "C", "Peace", "Palm", "Fist", "L", "Peace", "Palm", "Ok", "Peace", "Fist"]]
    out = []
    for k in range(n):
        seq = plans[k] if k < len(plans) and set(plans[k]) <= set(classes) else None
        if seq is None:
            seq = [classes[int(rng.integers(len(classes)))]]
            while len(seq) < length:
                g = classes[int(rng.integers(len(classes)))]
                if g != seq[-1]:
                    seq.append(g)
        script: Script = [("None", float(rng.uniform(0.3, 0.6)))]
        for g in seq:
            script.append((g, float(rng.uniform(0.8, 1.5))))
            if rng.random() < 0.6:
                script.append(("None", float(rng.uniform(0.3, 0.6))))
            if unknown and rng.random() < 0.35:
                script += [(UNKNOWN, float(rng.uniform(0.8, 1.5))), ("None", float(rng.uniform(0.3, 0.6)))]
        if script[-1][0] != "None":
            script.append(("None", 0.5))
        out.append(script)
    return out


def person_videos(classifier, person: PersonSet, *, seed: int = 0, codec: bool = True, chains: int = 3,
                  which: str = "test", **placement_kw) -> list[tuple[Script, list[tuple[str, float, bool]]]]:
    """Every ordered pair of the person's classes and `chains` longer chains, as webcam videos of
    their `which` frames: each script with the classifier's per-frame predictions on its video."""
    rng = np.random.default_rng(seed)
    frames = Frames(getattr(person.split, which))
    classes = [g for g in frames.labels() if g != "None"]
    scripts = pair_scripts(classes, rng) + chain_scripts(classes, rng, chains, unknown="None" in frames.labels())
    out = []
    for script in scripts:
        video = make_video(frames, script, rng, **placement_kw)
        out.append((script, predictions(classifier, mp4_round_trip(video.frames) if codec else video.frames)))
    return out


def judge_videos(videos, name: str, filter_cfg=None) -> dict:
    """Events of the temporal filter on each video's predictions, counted against its script."""
    total = Score()
    for script, preds in videos:
        total = total.add(score(expected(script), filtered(preds, FPS, filter_cfg)))
    s = total.summary()
    return {"set": name, "videos": len(videos), "gestures": s["expected"],
            "unknown_segments": sum(g == UNKNOWN for sc, _ in videos for g, _ in sc), "missed": s["missed"],
            "wrong": s["wrong"], "extra": s["extra"], "latency_median_ms": s["latency_median_ms"],
            "latency_max_ms": s["latency_max_ms"], "details": total.details}


def bench_person(classifier, person: PersonSet, *, filter_cfg=None, **kw) -> dict:
    """`person_videos` judged with the temporal filter: missed, wrong, extra events, latency."""
    return judge_videos(person_videos(classifier, person, **kw), person.name, filter_cfg)
