"""Temporal filter: noisy per-frame predictions in, one clean event per shown gesture out.

The paper published a prediction every 0.5 s and still saw false gestures when the hand left the
view or switched gestures (Section V). Here the filter holds a label (initially "None") and
changes it only on enough evidence, with hysteresis: the held label is sticky.

| held | to | evidence needed (`FilterConfig` defaults) | event |
|---|---|---|---|
| None | gesture G | G in `min_votes` of the last `window` frames (3 of 5), mean confidence >= 0.5 | G |
| gesture H | gesture G | G in `switch_votes` of the last `switch_window` (5 of 6), mean confidence >= 0.6 | G |
| gesture H | None | None in `release_votes` of the last `release_window` (7 of 8) | none |

A frame the classifier *abstains* on (a hand is there but the model is unsure: `uncertain`,
`ambiguous`, `two_blobs`) votes for nothing: it neither supports a gesture nor lets a held one
go. Only frames that positively show no command (no hand in view, or the model's own `None`: a
hand doing something outside our vocabulary) release a held gesture. Otherwise a held `C` whose
frames turn unsure for a moment would be let go and entered again: a second `C`, a second
cohesion step, that nobody showed.

So a gesture held for minutes gives one event, `Fist, C, Fist, C` gives four, `Fist, (hand
away), Fist` gives two; a held gesture whose frames flicker to another label for up to 4 frames
in a row (to None for up to 6), or now and then, gives nothing; the frames of a transition,
which rarely agree with each other or with confidence, give nothing. A frame the reject rule
turned to "None" because no hand is there, or because the model says None, votes None.

Latency from the first frame the classifier reads correctly: `min_votes - 1` frame periods when
the hand comes into view (67 ms at 30 frames/s), `switch_votes - 1` when it changes gesture
(133 ms). Chosen on webcam videos of three people's held-out frames and the scripted bench of
`hsi.vision.training.bench`, flicker cases included (`FilterConfig`).

Those windows count frames at 30 frames/s; `filter_at(fps)` scales them to the same durations for
another frame rate (a robot's Pi camera at 15 frames/s, a video at 25): every eyes factory call
does (`hsi.vision.eyes.make_eyes`), so one camera rate gives one filter wherever eyes are built.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from typing import NamedTuple

from hsi.vision.config import FilterConfig


ABSTAIN = "?"  # a frame's vote when the classifier abstained: for nothing

# the reject rule's reasons (`hsi.vision.classifier`) that mean "a hand, but unsure", not "no command"
ABSTAIN_REASONS = frozenset({"uncertain", "ambiguous", "two_blobs"})


BASE_FPS = 30.0
"""Frames/s at which `FilterConfig`'s windows were chosen."""


def filter_at(fps: float, base: FilterConfig = FilterConfig()) -> FilterConfig:
    """The temporal filter for frames at ``fps``: ``base``'s windows (counted in frames at
    `BASE_FPS`) scaled to the same durations, a window of 2 or more frames never below 2, and its
    votes the same share of it (rounded a quarter up: 3 of 5 at 30 frames/s is 2 of 3 at 15).
    ``base`` itself at 30 frames/s."""
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    k = fps / BASE_FPS

    def frames(n: int) -> int:
        return max(min(n, 2), math.ceil(n * k - 1e-9))

    def votes(v: int, n: int) -> int:
        return max(1, min(frames(n), round(v * frames(n) / n + 0.25)))

    return base.model_copy(update={
        "window": frames(base.window), "min_votes": votes(base.min_votes, base.window),
        "switch_window": frames(base.switch_window), "switch_votes": votes(base.switch_votes, base.switch_window),
        "release_window": frames(base.release_window), "release_votes": votes(base.release_votes, base.release_window)})


class Detection(NamedTuple):
    """One gesture event as the eyes emit it (`hsi.vision.eyes`)."""

    gesture: str  # one of hsi.GESTURES, never "None"
    confidence: float  # 0..1
    t: float  # s, on the operator's clock: when the event was emitted


class GestureFilter:
    """Feed one prediction per frame with `update`; it returns a `Detection` or None."""

    def __init__(self, cfg: FilterConfig = FilterConfig()) -> None:
        for votes, window, name in ((cfg.min_votes, cfg.window, "min_votes"),
                                    (cfg.switch_votes, cfg.switch_window, "switch_votes"),
                                    (cfg.release_votes, cfg.release_window, "release_votes")):
            if votes > window:
                raise ValueError(f"{name} ({votes}) cannot exceed its window ({window})")
        self.cfg = cfg
        self._frames: deque[tuple[str, float]] = deque(maxlen=max(cfg.window, cfg.switch_window, cfg.release_window))
        self.held = "None"

    def _support(self, label: str, window: int) -> tuple[int, float]:
        """(votes for `label` in the last `window` frames, their mean confidence)."""
        recent = list(self._frames)[-window:]
        confs = [c for lab, c in recent if lab == label]
        return len(confs), (sum(confs) / len(confs) if confs else 0.0)

    def update(self, label: str, confidence: float, t: float, abstain: bool = False) -> Detection | None:
        """One frame's prediction at time `t` (s); `abstain`: the classifier was unsure (the label is
        then "None" but votes for nothing). Returns the event this frame triggers, if any."""
        self._frames.append((ABSTAIN if abstain else label, float(confidence)))
        cfg = self.cfg
        if abstain or label == self.held:
            return None
        if label == "None":  # only a held gesture can be let go
            if self._support("None", cfg.release_window)[0] >= cfg.release_votes:
                self.held = "None"
            return None
        window, votes, conf = ((cfg.window, cfg.min_votes, cfg.min_confidence) if self.held == "None"
                               else (cfg.switch_window, cfg.switch_votes, cfg.switch_confidence))
        n, mean = self._support(label, window)
        if n >= votes and mean >= conf:
            self.held = label
            return Detection(label, mean, t)
        return None

    def tally(self) -> tuple[str, int, int, int]:
        """How close the next event is, for the operator's console: (the label other than the
        held one with most votes, its votes, the votes it needs, in a window of how many frames)."""
        cfg = self.cfg
        window, needed = (cfg.window, cfg.min_votes) if self.held == "None" else (cfg.switch_window, cfg.switch_votes)
        counts = Counter(lab for lab, _ in list(self._frames)[-window:] if lab not in (self.held, "None", ABSTAIN))
        if not counts:
            return "None", 0, needed, window
        label, votes = counts.most_common(1)[0]
        return label, votes, needed, window
