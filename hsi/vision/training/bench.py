"""The filter's scripted bench: sequences with a transition between every pair of gestures.

A script is a list of (label, seconds). `play` drives any `Eyes` with it frame by frame; `score`
matches the emitted events against the script: each gesture segment must produce exactly one event
of its label while it is shown; anything else is a false event, a segment without one a missed
event. Latency is measured from the segment's first frame (the hand starts to move) to its event.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import permutations

import numpy as np

from hsi import GESTURES
from hsi.operator.eyes import Detection, Eyes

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
    false: int = 0
    missed: int = 0
    latencies: list[float] = field(default_factory=list)
    details: list[str] = field(default_factory=list)

    def add(self, other: Score) -> Score:
        return Score(self.expected + other.expected, self.false + other.false, self.missed + other.missed,
                     self.latencies + other.latencies, self.details + other.details)

    def summary(self) -> dict:
        lat = np.array(self.latencies) if self.latencies else np.zeros(0)
        return {"expected": self.expected, "false": self.false, "missed": self.missed,
                "latency_median_ms": float(np.median(lat) * 1e3) if lat.size else None,
                "latency_max_ms": float(lat.max() * 1e3) if lat.size else None}


def score(script: Script, events: list[Detection], t0: float = 0.0) -> Score:
    """Match `events` to the gesture segments of `script`."""
    s = Score()
    start = t0
    used = set()
    for label, secs in script:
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
            s.details.append(f"false {e.gesture} at {e.t:.2f}s in {[g for g, _ in script]}")
    return s


def run_bench(make: callable, scripts: list[Script] | None = None) -> Score:
    """`make(i)` returns fresh eyes for script i; the summed score over every script."""
    total = Score()
    for i, script in enumerate(scripts if scripts is not None else transition_scripts()):
        eyes = make(i)
        total = total.add(score(script, play(eyes, script)))
    return total
