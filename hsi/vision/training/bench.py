"""The filter's scripted bench: transitions between every pair of gestures, and flicker cases.

A script is a list of (label, seconds). `play` drives any `Eyes` with it frame by frame; `score`
matches the emitted events against the script: each gesture segment must produce exactly one event
of its label while it is shown; anything else is a false event, a segment without one a missed
event. Latency is measured from the segment's first frame (the hand starts to move) to its event.

Flicker cases (`flicker_cases`, `FlickerSource`) hold a gesture while a few of its frames show
something else (another gesture, no hand, a hand half out of view): still exactly one event.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import permutations

import numpy as np

from hsi import GESTURES
from hsi.vision.eyes import Detection, Eyes

HANDS = GESTURES[:-1]
Script = list[tuple[str, float]]


def transition_scripts(hold_s: float = 1.0, gap_s: float = 0.5) -> list[Script]:
    """One script per ordered pair of distinct gestures (None -> A -> B -> None), plus the
    repetition `Fist, C, Fist, C` and the re-entry `Fist, None, Fist`."""
    scripts: list[Script] = [[("None", gap_s), (a, hold_s), (b, hold_s), ("None", gap_s)]
                             for a, b in permutations(HANDS, 2)]
    scripts.append([("None", gap_s)] + [(g, hold_s) for g in ("Fist", "C", "Fist", "C")] + [("None", gap_s)])
    scripts.append([("None", gap_s), ("Fist", hold_s), ("None", gap_s), ("Fist", hold_s), ("None", gap_s)])
    return scripts


def play(eyes: Eyes, script: Script, t0: float = 0.0) -> list[Detection]:
    """Show `script` to `eyes`, one `see` call per frame at `eyes.fps`; all events, oldest first."""
    events: list[Detection] = []
    n, t_end = 0, t0
    for label, secs in script:
        t_end += secs
        while t0 + n / eyes.fps < t_end - 1e-9:
            events += eyes.see(label, t0 + n / eyes.fps)
            n += 1
    return events


@dataclass
class Score:
    expected: int = 0
    false: int = 0  # = wrong + extra
    missed: int = 0
    latencies: list[float] = field(default_factory=list)
    details: list[str] = field(default_factory=list)
    wrong: int = 0  # an event of another label while a gesture is shown
    extra: int = 0  # a second event during one shown gesture, or an event while no hand is shown

    def add(self, other: Score) -> Score:
        return Score(self.expected + other.expected, self.false + other.false, self.missed + other.missed,
                     self.latencies + other.latencies, self.details + other.details,
                     self.wrong + other.wrong, self.extra + other.extra)

    def summary(self) -> dict:
        lat = np.array(self.latencies) if self.latencies else np.zeros(0)
        return {"expected": self.expected, "false": self.false, "missed": self.missed,
                "wrong": self.wrong, "extra": self.extra,
                "latency_median_ms": float(np.median(lat) * 1e3) if lat.size else None,
                "latency_max_ms": float(lat.max() * 1e3) if lat.size else None}


def score(script: Script, events: list[Detection], t0: float = 0.0) -> Score:
    """Match `events` to the gesture segments of `script`."""
    s = Score()
    start = t0
    used = set()
    spans = []
    for label, secs in script:
        spans.append((start, start + secs, label))
        end = start + secs
        inside = [i for i, e in enumerate(events) if start - 1e-9 <= e.t < end - 1e-9]
        if label != "None":
            s.expected += 1
            hit = next((i for i in inside if events[i].gesture == label), None)
            if hit is None:
                s.missed += 1
                s.details.append(f"missed {label} at {start:.2f}s in {[g for g, _ in script]}")
            else:
                used.add(hit)
                s.latencies.append(events[hit].t - start)
        start = end
    for i, e in enumerate(events):
        if i not in used:
            s.false += 1
            shown = next((lab for a, b, lab in spans if a - 1e-9 <= e.t < b - 1e-9), "None")
            if shown not in ("None", e.gesture):
                s.wrong += 1
            else:
                s.extra += 1
            s.details.append(f"false {e.gesture} at {e.t:.2f}s (showing {shown}) in {[g for g, _ in script]}")
    return s


def run_bench(make: callable, scripts: list[Script] | None = None) -> Score:
    """`make(i)` returns fresh eyes for script i; the summed score over every script."""
    total = Score()
    for i, script in enumerate(scripts if scripts is not None else transition_scripts()):
        eyes = make(i)
        total = total.add(score(script, play(eyes, script)))
    return total


# --- flicker cases: a held gesture whose frames briefly show something else -------------------

@dataclass(frozen=True)
class Flicker:
    """From `t` (s) on, `frames` bursts of `run` consecutive frames, a burst every `every` frames
    (`every` 1 and `run` 1: `frames` frames in a row), show `what` instead of the held gesture:
    another gesture's name, "black" (the hand lost for a moment) or "partial" (the hand slid half
    out of view)."""

    t: float
    frames: int
    what: str
    every: int = 1
    run: int = 1


FlickerCase = tuple[Script, list[Flicker]]


def flicker_cases(gap_s: float = 0.5) -> list[FlickerCase]:
    """Held gestures with 1- to 4-frame flickers to another gesture, intermittent flicker (one
    frame in three, two in three), the hand lost for two frames, the hand slipping half out for 3-4
    frames; one with a real change after the flicker. Each held segment expects exactly one event."""
    n = ("None", gap_s)
    return [
        ([n, ("Palm", 2.0), n], [Flicker(gap_s + 0.8, 1, "Fist"), Flicker(gap_s + 1.4, 2, "Fist")]),
        ([n, ("Peace", 2.0), n], [Flicker(gap_s + 1.0, 3, "Fist")]),
        ([n, ("Palm", 2.0), n], [Flicker(gap_s + 1.0, 4, "Fist")]),
        ([n, ("Fist", 2.0), n], [Flicker(gap_s + 0.6, 10, "C", every=3)]),
        ([n, ("Palm", 2.0), n], [Flicker(gap_s + 0.6, 5, "Fist", every=3, run=2)]),  # F F P F F P ...
        ([n, ("Peace", 2.0), n], [Flicker(gap_s + 0.6, 5, "C", every=3, run=2)]),
        ([n, ("L", 2.0), n], [Flicker(gap_s + 1.0, 2, "black")]),
        ([n, ("Ok", 2.0), n], [Flicker(gap_s + 1.0, 3, "partial")]),
        ([n, ("Palm", 2.0), n], [Flicker(gap_s + 1.0, 4, "partial")]),
        ([n, ("C", 2.0), n], [Flicker(gap_s + 0.7, 2, "Ok"), Flicker(gap_s + 1.3, 2, "Palm")]),
        ([n, ("Fist", 1.5), ("C", 1.5), n], [Flicker(gap_s + 0.7, 2, "C"), Flicker(gap_s + 2.2, 2, "Fist")]),
    ]


class FlickerSource:
    """A frame source (`frame(shown, t)`, as `hsi.vision.eyes.VisionEyes` takes) that passes
    `base` through except during the flickers, when `substitute(label)` gives another gesture's
    frame."""

    def __init__(self, base, flickers: list[Flicker], substitute, fps: float = 30.0) -> None:
        self.base, self.substitute, self.fps = base, substitute, fps
        self._at: dict[int, str] = {}
        for f in flickers:
            first = round(f.t * fps)
            for i in range(f.frames):
                for j in range(f.run):
                    self._at[first + i * f.every + j] = f.what

    def frame(self, shown: str, t: float) -> np.ndarray:
        img = self.base.frame(shown, t)
        what = self._at.get(round(t * self.fps))
        if what is None:
            return img
        if what == "black":
            return np.zeros_like(img)
        if what == "partial":  # slid down until about half of it is out of view
            out = np.zeros_like(img)
            h = img.shape[0]
            out[h // 2 :] = img[: h - h // 2]
            return out
        return self.substitute(what)


def run_flicker_bench(make, cases: list[FlickerCase] | None = None) -> Score:
    """`make(i, flickers)` returns fresh eyes for case i whose frames flicker as given."""
    total = Score()
    for i, (script, flickers) in enumerate(cases if cases is not None else flicker_cases()):
        total = total.add(score(script, play(make(i, flickers), script)))
    return total


class SuiteVideo:
    """A frame source (`frame(shown, t)`) that plays a shift suite like a video of another
    pipeline: each label's frames in their order (consecutive held-out frames), cut straight from
    one gesture to the next, black for None."""

    def __init__(self, frames: list[np.ndarray], labels: list[str]) -> None:
        self.by_label: dict[str, list[np.ndarray]] = {}
        for f, g in zip(frames, labels):
            self.by_label.setdefault(g, []).append(f)
        self._pos: dict[str, int] = {}
        self._black = np.zeros((120, 160), np.uint8)

    def frame(self, shown: str, t: float) -> np.ndarray:
        if shown == "None" or shown not in self.by_label:
            return self._black
        i = self._pos.get(shown, 0)
        self._pos[shown] = i + 1
        frames = self.by_label[shown]
        return frames[i % len(frames)]
