"""The operator's eyes: what turns a hand into gesture events (`Detection`s), in one place.

The scripted operator decides *what the hand shows* at every instant and asks its `Eyes` what
they make of it (`see(shown, t)`); the live operator hands camera frames to `FrameEyes`
(`see_frame(frame, t)`). Either way the swarm sees only the events, so any eyes plug in:

| eyes (`make_eyes(kind)`) | what they do                                                         |
|--------------------------|----------------------------------------------------------------------|
| `label`                  | `LabelEyes`: perfect, no vision (an event per change of hand); no torch |
| `render`                 | `VisionEyes`: rendered silhouettes through the classifier and the filter |
| `frames`                 | `VisionEyes` on real silhouettes from a folder (`FrameBank`)            |
| `live`                   | `VisionEyes` for `see_frame`: camera or recorded frames; with the landmark recognizer `LandmarkEyes` |

`make_eyes` is the one factory of eyes: the operator (scripted or live), ``hsi run``, ``hsi
robot`` and the simulated onboard cameras all call it, so a camera's frame rate gives the same
temporal filter wherever eyes are built (`hsi.vision.filter.filter_at`). It takes the recognizer
(`hsi.config.Recognizer`: the silhouette CNN, or hand landmarks for colour frames;
`hsi.vision.recognizer`). The silhouette classifier runs on torch for `.pt` weights and on
onnxruntime, with no torch in the process, for `.onnx` weights (`hsi export`; `hsi.vision.loader`);
the landmark recognizer always on onnxruntime.

`VisionEyes`: for the label the scripted hand shows it makes frames at `fps`, either rendered (`hsi.vision.render.HandRenderer`, with the hand entering, leaving and
morphing between gestures) or real silhouettes from a folder (`hsi.vision.frame_bank.FrameBank`). Every frame goes through the classifier and the
`GestureFilter`; `see` returns the events. Deterministic for a given seed.

For live sources, `see_frame(frame, t)` takes one camera or video frame; with
`silhouette="background"` the first `background_frames` frames are learnt as the empty scene.
`LandmarkEyes` are the same eyes with the landmark recognizer: colour frames, the hand it found
(21 landmarks and the box they were read in) in their `view` for the console.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Literal, Protocol

import numpy as np

from hsi import GESTURES
from hsi.config import Recognizer
from hsi.messages import EyesView, HandSeen
from hsi.vision.config import FilterConfig, RenderConfig
from hsi.vision.filter import ABSTAIN_REASONS, Detection, GestureFilter, filter_at
from hsi.vision.frame_bank import FrameBank
from hsi.vision.preprocess import BackgroundSubtractor, silhouette
from hsi.vision.render import HandRenderer

if TYPE_CHECKING:  # a classifier is loaded only when vision eyes are made (torch's needs torch)
    from hsi.vision.classifier import GestureClassifier
    from hsi.vision.landmarks.recognizer import LandmarkRecognizer
    from hsi.vision.onnx_classifier import OnnxGestureClassifier
    from hsi.vision.recognizer import Recognizes

__all__ = ["Detection", "Eyes", "FrameBank", "FrameEyes", "LabelEyes", "LandmarkEyes", "VisionEyes", "make_eyes"]
KINDS = ("label", "render", "frames", "live")


class Eyes(Protocol):
    """Eyes for a scripted hand."""

    fps: float
    """Frames per second at which `see` wants to be called."""

    def see(self, shown: str, t: float) -> list[Detection]:
        """Advance to time `t` (s): the hand has shown `shown` ("None" = no hand) since the
        previous call. Returns the events emitted in (previous t, t], oldest first."""
        ...

    def view(self, t: float, shown: str | None) -> EyesView | None:
        """What the eyes made of their latest frame, for a console (`hsi.operator.feedback`)."""
        ...

    def jpeg(self) -> bytes | None:
        """The latest frame beside its silhouette, one JPEG; None for eyes without frames."""
        ...


class FrameEyes(Protocol):
    """Eyes for real frames (a camera or a recording)."""

    def see_frame(self, frame: np.ndarray, t: float) -> list[Detection]:
        """One frame taken at `t` (s) -> the events it triggers."""
        ...

    def view(self, t: float, shown: str | None) -> EyesView | None: ...

    def jpeg(self) -> bytes | None: ...


class LabelEyes:
    """Perfect eyes: an event each time the hand starts showing a gesture other than "None"."""

    def __init__(self, fps: float = 30.0) -> None:
        self.fps = fps
        self._last = "None"

    def see(self, shown: str, t: float) -> list[Detection]:
        changed, self._last = shown != self._last, shown
        return [Detection(shown, 1.0, t)] if changed and shown != "None" else []

    def view(self, t: float, shown: str | None) -> EyesView:
        """What the hand shows is what they see."""
        label = shown or "None"
        return EyesView(stamp=t, predicted=label, candidate=label, votes=1, held=self._last, shown=shown or "")

    def jpeg(self) -> None:
        return None


Silhouetting = Literal["threshold", "background"]


@dataclass
class FrameLog:
    """What the eyes saw, for benches and debugging (kept only when `keep_log` is set)."""

    t: list[float] = field(default_factory=list)
    shown: list[str] = field(default_factory=list)
    predicted: list[str] = field(default_factory=list)
    confidence: list[float] = field(default_factory=list)


class VisionEyes:
    """`Eyes` through the camera pipeline: frames -> classifier -> temporal filter -> events.

    ``filter_cfg`` is the filter at 30 frames/s: its windows are scaled to ``fps`` (`filter_at`)."""

    recognizer = Recognizer.SILHOUETTE

    def __init__(self, classifier: GestureClassifier | OnnxGestureClassifier | Recognizes, *, fps: float = 30.0,
                 frames: FrameBank | None = None, seed: int = 0, filter_cfg: FilterConfig = FilterConfig(),
                 render_cfg: RenderConfig = RenderConfig(), silhouette: Silhouetting = "threshold",
                 background_frames: int = 30, keep_log: bool = False) -> None:
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        self.classifier = classifier
        self.fps = float(fps)
        self.filter = GestureFilter(filter_at(self.fps, filter_cfg))
        self._source: Callable[[str, float], np.ndarray] = (frames.frame if frames is not None
                                                           else HandRenderer(seed, render_cfg).frame)
        self._next_t: float | None = None
        self._silhouetting = silhouette
        self._bg = BackgroundSubtractor(self.classifier.preprocess_cfg) if silhouette == "background" else None
        self._bg_left = background_frames
        self.log: FrameLog | None = FrameLog() if keep_log else None
        self.last: tuple[np.ndarray, object, str | None] | None = None  # (frame, Prediction, shown): for a console

    def see(self, shown: str, t: float) -> list[Detection]:
        """Frames at 1/fps intervals up to `t` (s) showing `shown`; returns the emitted events."""
        if shown not in GESTURES:
            raise ValueError(f"unknown gesture {shown!r}; expected one of {GESTURES}")
        if self._next_t is None:
            self._next_t = t
        out: list[Detection] = []
        dt = 1.0 / self.fps
        while self._next_t <= t + 1e-9:
            tf = self._next_t
            out += self._classify(self._source(shown, tf), tf, shown)
            self._next_t = tf + dt
        return out

    def see_frame(self, frame: np.ndarray, t: float) -> list[Detection]:
        """One live frame (any size, greyscale or BGR) taken at `t` (s) -> events."""
        if self._bg is not None:
            if self._bg_left > 0:  # still learning the empty scene
                self._bg.learn(frame)
                self._bg_left -= 1
                return []
            frame = self._bg(frame)
        return self._classify(frame, t, None)

    def view(self, t: float, shown: str | None) -> EyesView | None:
        """The latest frame's per-class probabilities and why it gave no command, the filter's
        candidate, votes and held gesture."""
        if self.last is None:
            return None
        frame, p, shown_then = self.last
        candidate, votes, needed, window = self.filter.tally()
        return EyesView(stamp=t, probs={g: round(float(v), 4) for g, v in p.probs.items()}, predicted=p.gesture,
                        candidate=candidate, votes=votes, needed=needed, window=window,
                        held=self.filter.held, shown=shown_then or "", reason=p.reason or "",
                        recognizer=self.recognizer.value, hand=self._hand_seen(frame))

    def jpeg(self, height: int = 160) -> bytes | None:
        """The latest frame as the console shows it (`picture`), ``height`` px high, one JPEG."""
        if self.last is None:
            return None
        import cv2

        ok, buf = cv2.imencode(".jpg", self.picture(self.last[0], height), [cv2.IMWRITE_JPEG_QUALITY, 80])
        return buf.tobytes() if ok else None

    def picture(self, frame: np.ndarray, height: int) -> np.ndarray:
        """The frame | its silhouette, side by side, ``height`` px high (BGR)."""
        sil = silhouette(frame, self.classifier.preprocess_cfg)
        return np.hstack([fit(frame, height), np.full((height, 4, 3), 80, np.uint8), fit(sil, height)])

    def _hand_seen(self, frame: np.ndarray):
        """The hand found in ``frame``, for the console (`hsi.messages.HandSeen`): none from silhouettes."""
        return None

    def _classify(self, frame: np.ndarray, t: float, shown: str | None) -> list[Detection]:
        p = self.classifier.predict(frame)
        self.last = (frame, p, shown)
        if self.log is not None:
            self.log.t.append(t)
            self.log.shown.append(shown or "")
            self.log.predicted.append(p.gesture)
            self.log.confidence.append(p.confidence)
        d = self.filter.update(p.gesture, p.confidence, t, abstain=p.reason in ABSTAIN_REASONS)
        return [d] if d is not None else []


def fit(img: np.ndarray, height: int) -> np.ndarray:
    """A greyscale or BGR uint8 picture as BGR, ``height`` px high, its aspect kept."""
    import cv2

    img = img.astype(np.uint8)
    img = img if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    h, w = img.shape[:2]
    return cv2.resize(img, (max(1, round(w * height / h)), height), interpolation=cv2.INTER_AREA)


LO, HI = -1.0, 2.0  # the bounds of a `hsi.messages.Fraction`


class LandmarkEyes(VisionEyes):
    """`VisionEyes` on the hand-landmark recognizer (`hsi.vision.landmarks.recognizer`), for live
    colour frames: the same filter and the same rule for frames that give no command
    (``uncertain`` and ``ambiguous`` abstain; ``no_hand`` and ``unknown_shape`` vote None); the
    picture is the colour frame itself and the view carries the hand found (21 landmarks, the
    box they were read in, as fractions of the frame) for the console to draw over it."""

    recognizer = Recognizer.LANDMARKS

    def __init__(self, recognizer: LandmarkRecognizer, *, fps: float = 30.0, seed: int = 0,
                 filter_cfg: FilterConfig = FilterConfig(), keep_log: bool = False) -> None:
        super().__init__(recognizer, fps=fps, seed=seed, filter_cfg=filter_cfg, keep_log=keep_log)

    def picture(self, frame: np.ndarray, height: int) -> np.ndarray:
        """The colour frame, ``height`` px high: the console draws the hand over it."""
        return fit(frame, height)

    def jpeg(self, height: int = 240) -> bytes | None:
        """The latest frame, 240 px high (a colour frame needs more pixels than a silhouette)."""
        return super().jpeg(height)

    def _hand_seen(self, frame: np.ndarray) -> HandSeen | None:
        hand = self.classifier.last_hand  # (of the frame it read last: this one)
        if hand is None:
            return None
        h, w = frame.shape[:2]

        def fractions(xy: np.ndarray) -> list[tuple[float, float]]:
            f = np.clip(np.asarray(xy, np.float64)[:, :2] / (w, h), LO, HI)
            return [(round(float(x), 4), round(float(y), 4)) for x, y in f]

        return HandSeen(points=fractions(hand.points), box=fractions(hand.box),
                        right=float(np.clip(hand.handedness, 0.0, 1.0)), tracked=bool(hand.tracked))


def make_eyes(kind: str = "render", *, recognizer: Recognizer = Recognizer.SILHOUETTE, frames_dir: str | Path | None = None,
              weights: str | Path | None = None, seed: int = 0, fps: float = 30.0, filter_cfg: FilterConfig = FilterConfig(),
              silhouette: Silhouetting = "threshold", threads: int | None = 1, tracking: bool = True,
              classifier: object | None = None) -> Eyes:
    """Eyes by name (see the module docstring), the one factory: "label", "render" (with
    `frames_dir`: real frames instead), "frames" (real frames from `frames_dir`) or "live".

    ``recognizer``: the silhouette CNN (`weights`: `.pt` on torch, `.onnx` on onnxruntime with no
    torch imported) or hand landmarks (`weights`: the landmark classifier; live eyes only, no
    background subtraction). ``fps``: the frames' rate; the filter (``filter_cfg``, at 30 frames/s)
    is scaled to it. `threads` sets torch's (process-wide) or onnxruntime's (per-session) thread
    count; one thread is the fastest for batch-1 inference here. ``tracking`` (landmarks): follow
    the hand from frame to frame instead of detecting the palm in every frame. ``classifier``: a
    silhouette classifier already loaded, shared by many eyes (each has its own filter; a
    landmark recognizer tracks one camera's hand and is not shared). `ValueError` with one line on
    a bad kind, folder, weights file or combination."""
    if kind not in KINDS:
        raise ValueError(f"unknown eyes {kind!r}: use {', '.join(KINDS)}")
    recognizer = Recognizer(recognizer)
    if kind == "label":
        return LabelEyes(fps)
    if kind == "frames" and frames_dir is None:
        raise ValueError("frames eyes need a folder of silhouettes (frames_dir)")
    if recognizer is Recognizer.LANDMARKS:
        if kind != "live":
            raise ValueError(f"landmark eyes read camera or video frames (live eyes), not {kind} silhouettes: "
                             "use the silhouette recognizer")
        if silhouette != "threshold":
            raise ValueError("background subtraction makes silhouettes: it goes with the silhouette recognizer")
        if classifier is not None:
            raise ValueError("a landmark recognizer follows one camera's hand: every eyes need their own")
        from hsi.vision.recognizer import load_recognizer

        rec = load_recognizer(recognizer, weights, threads=threads or 1, tracking=tracking)
        return LandmarkEyes(rec, fps=fps, seed=seed, filter_cfg=filter_cfg)
    if classifier is None:
        from hsi.vision.loader import load_classifier

        classifier = load_classifier(weights, threads=threads)
    bank = FrameBank.from_folder(frames_dir, seed=seed, pre=classifier.preprocess_cfg) if frames_dir is not None and kind != "live" else None
    return VisionEyes(classifier, fps=fps, frames=bank, seed=seed, filter_cfg=filter_cfg, silhouette=silhouette)
