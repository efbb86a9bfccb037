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

import numpy as np

from hsi.messages import EyesView
from hsi.transport import Bus, Keys

FRAME_HEIGHT = 160  # px of each half of the JPEG


def eyes_view(eyes, t: float, shown: str | None) -> EyesView | None:
    """What ``eyes`` made of their latest frame (any eyes: vision eyes say more than label eyes)."""
    last = getattr(eyes, "last", None)
    filt = getattr(eyes, "filter", None)
    if last is not None and filt is not None:
        _frame, p, shown_then = last
        candidate, votes, needed, window = filt.tally()
        return EyesView(stamp=t, probs={g: round(float(v), 4) for g, v in p.probs.items()}, predicted=p.gesture,
                        candidate=candidate, votes=votes, needed=needed, window=window,
                        held=filt.held, shown=shown_then or "")
    if hasattr(eyes, "_last"):  # label eyes: what the hand shows is what they see
        label = shown or "None"
        return EyesView(stamp=t, predicted=label, candidate=label, votes=1, held=eyes._last, shown=shown or "")
    return None


def eyes_jpeg(eyes) -> bytes | None:
    """The latest frame | its silhouette, one JPEG (None for eyes without frames)."""
    last = getattr(eyes, "last", None)
    if last is None:
        return None
    import cv2

    from hsi.vision.preprocess import silhouette

    frame = last[0]
    cfg = eyes.classifier.preprocess_cfg
    sil = silhouette(frame, cfg)

    def fit(img: np.ndarray) -> np.ndarray:
        img = img if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        h, w = img.shape[:2]
        return cv2.resize(img, (max(1, round(w * FRAME_HEIGHT / h)), FRAME_HEIGHT), interpolation=cv2.INTER_AREA)

    side = np.hstack([fit(frame.astype(np.uint8)), np.full((FRAME_HEIGHT, 4, 3), 80, np.uint8), fit(sil)])
    ok, buf = cv2.imencode(".jpg", side, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return buf.tobytes() if ok else None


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

    def tick(self, eyes, t: float, shown: str | None = None) -> None:
        while (item := self._watch.get_nowait()) is not None:
            (self.consoles.add if item[1].alive else self.consoles.discard)(item[1].key)
        if not self.consoles:
            return
        wall = time.monotonic()
        slack = 1e-3  # s: frames exactly 1/15 s apart (every other frame at 30 fps) pass despite rounding
        if t - self._last_t < self.period - slack or wall - self._last_wall < self.period - slack:
            return
        self._last_t, self._last_wall = t, wall
        view = eyes_view(eyes, t, shown)
        if view is not None:
            self.bus.put(self.keys.operator_eyes, view)
        jpeg = eyes_jpeg(eyes)
        if jpeg is not None:
            self.bus.put_bytes(self.keys.operator_frame, jpeg)
        self.published += 1

    def close(self) -> None:
        self._watch.close()
