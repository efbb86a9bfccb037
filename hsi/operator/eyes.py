"""What turns the operator's hand into gesture events.

The scripted operator decides *what the hand shows* at every instant; an `Eyes` object turns
that into the debounced gesture events that go on the bus. `LabelEyes` reads the label off
directly (no camera); `hsi.vision.eyes.VisionEyes` renders or loads frames for the shown
gesture, runs the silhouette pipeline and the classifier on them, and filters the per-frame
predictions. The swarm side sees only the events, so either can be plugged in.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol


class Detection(NamedTuple):
    """One gesture event as the eyes emit it."""

    gesture: str  # one of hsi.GESTURES, never "None"
    confidence: float  # 0..1
    t: float  # seconds, on the operator's clock: when the event was emitted


class Eyes(Protocol):
    fps: float
    """Frames per second at which `see` wants to be called."""

    def see(self, shown: str, t: float) -> list[Detection]:
        """Advance to time `t` (s): the hand has shown `shown` ("None" = no hand) since the
        previous call. Returns the events emitted in (previous t, t], oldest first."""
        ...


class LabelEyes:
    """Perfect eyes: an event each time the hand starts showing a gesture other than "None"."""

    def __init__(self, fps: float = 30.0) -> None:
        self.fps = fps
        self._last = "None"

    def see(self, shown: str, t: float) -> list[Detection]:
        changed, self._last = shown != self._last, shown
        return [Detection(shown, 1.0, t)] if changed and shown != "None" else []
