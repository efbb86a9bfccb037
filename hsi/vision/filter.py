"""Temporal filter: noisy per-frame predictions in, one clean event per shown gesture out.

The paper published a prediction every 0.5 s and still saw false gestures when the hand left the
view or switched gestures (Section V). Here a label *dominates* when at least `min_votes` of the
last `window` frames name it with a mean confidence of at least `min_confidence`. The filter holds
the last dominant label; when a different label comes to dominate, the held label changes, and
if the new one is a gesture (not "None") one event is emitted. So a gesture held for minutes
gives one event, `Fist, C, Fist, C` gives four, and `Fist, (hand away), Fist` gives two; frames
of a transition, which rarely agree with each other or with confidence, give none.

Latency: the event comes `min_votes - 1` frame periods after the first frame that the classifier
reads correctly (100 ms at 30 frames/s with the defaults:
4 of 5 frames, mean confidence >= 0.5, chosen on the scripted bench of `hsi.vision.training.bench`: 3 of 4
already gave false events there).
"""

from __future__ import annotations

from collections import Counter, deque

from hsi.operator.eyes import Detection
from hsi.vision.config import FilterConfig


class GestureFilter:
    """Feed one prediction per frame with `update`; it returns a `Detection` or None."""

    def __init__(self, cfg: FilterConfig = FilterConfig()) -> None:
        if cfg.min_votes > cfg.window:
            raise ValueError(f"min_votes ({cfg.min_votes}) cannot exceed window ({cfg.window})")
        self.cfg = cfg
        self._window: deque[tuple[str, float]] = deque(maxlen=cfg.window)
        self.held = "None"

    def reset(self) -> None:
        self._window.clear()
        self.held = "None"

    def dominant(self) -> tuple[str, float] | None:
        """(label, mean confidence) of the label dominating the window, or None."""
        if not self._window:
            return None
        label, votes = Counter(lab for lab, _ in self._window).most_common(1)[0]
        if votes < self.cfg.min_votes:
            return None
        conf = sum(c for lab, c in self._window if lab == label) / votes
        return (label, conf) if conf >= self.cfg.min_confidence else None

    def update(self, label: str, confidence: float, t: float) -> Detection | None:
        """One frame's prediction at time `t` (s). Returns the event this frame triggers, if any."""
        self._window.append((label, float(confidence)))
        dom = self.dominant()
        if dom is None or dom[0] == self.held:
            return None
        self.held = dom[0]
        return None if dom[0] == "None" else Detection(dom[0], dom[1], t)
