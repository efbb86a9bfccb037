"""What the operator's eyes see, for the console: published only while a console is up.

`EyesFeed.tick(eyes, t)` after each frame the eyes saw: while some process holds the liveliness
token ``hsi/alive/console`` it publishes an `EyesView` on ``hsi/operator/eyes`` (the frame's
per-class probabilities, the filter's candidate and votes, the held gesture) and, for eyes that
see frames, a JPEG of the frame and its silhouette side by side on ``hsi/operator/frame``, at
most ``max_hz`` times a second on both the run's clock and the wall clock (a simulated run at
80x real time does not encode 80x the frames). Without a console it costs one dictionary look-up.
"""

from __future__ import annotations

import time

from hsi.transport import Bus, Keys
from hsi.vision.eyes import Eyes, FrameEyes


class EyesFeed:
    """Publishes the eyes' view while a console is up (see the module docstring)."""

    def __init__(self, bus: Bus, keys: Keys, *, max_hz: float = 15.0) -> None:
        self.bus, self.keys = bus, keys
        self.period = 1.0 / max_hz
        self.consoles: set[str] = set()
        self._watch = bus.watch_presence(keys.alive("console"))
        self._last_t = -1e18
        self._last_wall = -1e18
        self.published = 0

    def tick(self, eyes: Eyes | FrameEyes, t: float, shown: str | None = None) -> None:
        while (item := self._watch.get_nowait()) is not None:
            (self.consoles.add if item[1].alive else self.consoles.discard)(item[1].key)
        if not self.consoles:
            return
        wall = time.monotonic()
        slack = 1e-3  # s: frames exactly 1/15 s apart (every other frame at 30 fps) pass despite rounding
        if t - self._last_t < self.period - slack or wall - self._last_wall < self.period - slack:
            return
        self._last_t, self._last_wall = t, wall
        if (view := eyes.view(t, shown)) is not None:
            self.bus.put(self.keys.operator_eyes, view)
        if (jpeg := eyes.jpeg()) is not None:
            self.bus.put_bytes(self.keys.operator_frame, jpeg)
        self.published += 1

    def close(self) -> None:
        self._watch.close()
