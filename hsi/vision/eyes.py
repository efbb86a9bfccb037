"""The operator's eyes: what turns a hand into gesture events (`Detection`s), in one place.

The scripted operator decides *what the hand shows* at every instant and asks its `Eyes` what
they make of it (`see(shown, t)`); the live operator hands camera frames to `FrameEyes`
(`see_frame(frame, t)`). Either way the swarm sees only the events, so any eyes plug in:

| eyes (`make_eyes(kind)`) | what they do                                                         |
|--------------------------|----------------------------------------------------------------------|
| `label`                  | `LabelEyes`: perfect, no vision (an event per change of hand); no torch |
| `render`                 | `VisionEyes`: rendered silhouettes through the classifier and the filter |
| `frames`                 | `VisionEyes` on real silhouettes from a folder (`FrameBank`)            |
| `live`                   | `VisionEyes` for `see_frame`: camera or recorded frames                 |

The `VisionEyes` classifier runs on torch for `.pt` weights and on onnxruntime, with no torch in
the process, for `.onnx` weights (`hsi export`; `hsi.vision.loader`).

`VisionEyes`: for the label the scripted hand shows it makes frames at `fps`, either rendered (`hsi.vision.render.Hand`, with the hand entering, leaving and
morphing between gestures) or real silhouettes from a folder (`FrameBank`: subfolders named by
label or dataset-prefixed files; consecutive frames of a class are played in order, like video,
with a short morph or slide as transition). Every frame goes through the classifier and the
`GestureFilter`; `see` returns the events. Deterministic for a given seed.

For live sources, `see_frame(frame, t)` takes one camera or video frame; with
`silhouette="background"` the first `background_frames` frames are learnt as the empty scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Literal, Protocol

import numpy as np

from hsi import GESTURES
from hsi.messages import EyesView
from hsi.sources import read_image
from hsi.vision.shapes import affine
from hsi.vision.config import FilterConfig, PreprocessConfig, RenderConfig
from hsi.vision.dataset import DatasetError, Sample, list_samples, none_silhouette
from hsi.vision.filter import ABSTAIN_REASONS, Detection, GestureFilter
from hsi.vision.preprocess import BackgroundSubtractor, silhouette
from hsi.vision.render import Hand, morph

if TYPE_CHECKING:  # a classifier is loaded only when vision eyes are made (torch's needs torch)
    from hsi.vision.classifier import GestureClassifier
    from hsi.vision.onnx_classifier import OnnxGestureClassifier

__all__ = ["Detection", "Eyes", "FrameBank", "FrameEyes", "LabelEyes", "VisionEyes", "make_eyes"]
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


class FrameBank:
    """Real silhouettes by label, played like video: each time a label is shown again the bank
    starts at a random frame of that class and walks forward through consecutive frames."""

    def __init__(self, samples: list[Sample], *, seed: int = 0, transition_frames: int = 4,
                 pre: PreprocessConfig = PreprocessConfig(), name: str = "frames") -> None:
        self.pre = pre
        self.by_label: dict[str, list[Path]] = {}
        for s in sorted(samples, key=lambda s: (s.label, s.frame)):
            self.by_label.setdefault(s.label, []).append(s.path)
        missing = [g for g in GESTURES[:-1] if g not in self.by_label]
        if missing:
            raise DatasetError(f"{name}: no frames for {', '.join(missing)}")
        self.rng = np.random.default_rng(seed)
        self.transition_frames = transition_frames
        self._shown = "None"
        self._pos = 0
        self._last: np.ndarray | None = None
        self._from: np.ndarray | None = None
        self._k = transition_frames  # frames since the last change
        self._cache: dict[Path, np.ndarray] = {}

    @classmethod
    def from_folder(cls, root: str | Path, **kw) -> FrameBank:
        """Every labelled image under `root` (subfolders by label or dataset-prefixed files)."""
        return cls(list_samples(root), name=str(root), **kw)

    def _sil(self, p: Path) -> np.ndarray:
        if p not in self._cache:
            self._cache[p] = silhouette(read_image(p), self.pre)
        return self._cache[p]

    def _next_of(self, label: str) -> np.ndarray:
        if label == "None" and "None" not in self.by_label:
            return none_silhouette(self.rng, self.pre)
        paths = self.by_label[label]
        img = self._sil(paths[self._pos % len(paths)])
        self._pos += 1
        return img

    def frame(self, shown: str, t: float) -> np.ndarray:
        if shown not in GESTURES:
            raise ValueError(f"unknown gesture {shown!r}; expected one of {GESTURES}")
        if shown != self._shown:
            self._from = self._last if self._last is not None else np.zeros_like(self._next_of("None"))
            prev, self._shown, self._k = self._shown, shown, 0
            self._prev = prev
            if shown != "None" and shown in self.by_label:
                self._pos = int(self.rng.integers(len(self.by_label[shown])))
        target = self._next_of(shown)
        n = self.transition_frames
        if self._k < n:
            u = (self._k + 1) / (n + 1)
            size = target.shape[0]
            if self._prev == "None" and shown != "None":  # slide in from below
                img = affine(target, scale=1.0, angle_deg=0.0, shift=(0.0, (1 - u) * size * 0.6), anchor=(0, 0))
            elif shown == "None" and self._from is not None and self._from.any():  # slide out downwards
                img = affine(self._from, scale=1.0, angle_deg=0.0, shift=(0.0, u * size * 0.6), anchor=(0, 0))
            elif self._from is not None and self._from.any():
                img = morph(self._from, target, u)
            else:
                img = target
        else:
            img = target
        self._k += 1
        self._last = img if shown != "None" else None
        return img


Silhouetting = Literal["threshold", "background"]


@dataclass
class FrameLog:
    """What the eyes saw, for benches and debugging (kept only when `keep_log` is set)."""

    t: list[float] = field(default_factory=list)
    shown: list[str] = field(default_factory=list)
    predicted: list[str] = field(default_factory=list)
    confidence: list[float] = field(default_factory=list)


class VisionEyes:
    """`Eyes` through the camera pipeline: frames -> classifier -> temporal filter -> events."""

    def __init__(self, classifier: GestureClassifier | OnnxGestureClassifier, *, fps: float = 30.0,
                 frames: FrameBank | None = None, seed: int = 0, filter_cfg: FilterConfig = FilterConfig(),
                 render_cfg: RenderConfig = RenderConfig(), silhouette: Silhouetting = "threshold",
                 background_frames: int = 30, keep_log: bool = False) -> None:
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        self.classifier = classifier
        self.fps = float(fps)
        self.filter = GestureFilter(filter_cfg)
        self._source: Callable[[str, float], np.ndarray] = (frames.frame if frames is not None
                                                           else Hand(seed, render_cfg).frame)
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
        """The latest frame's per-class probabilities, the filter's candidate, votes and held gesture."""
        if self.last is None:
            return None
        _frame, p, shown_then = self.last
        candidate, votes, needed, window = self.filter.tally()
        return EyesView(stamp=t, probs={g: round(float(v), 4) for g, v in p.probs.items()}, predicted=p.gesture,
                        candidate=candidate, votes=votes, needed=needed, window=window,
                        held=self.filter.held, shown=shown_then or "")

    def jpeg(self, height: int = 160) -> bytes | None:
        """The latest frame | its silhouette, ``height`` px high, one JPEG."""
        if self.last is None:
            return None
        import cv2

        frame = self.last[0]
        sil = silhouette(frame, self.classifier.preprocess_cfg)

        def fit(img: np.ndarray) -> np.ndarray:
            img = img if img.ndim == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
            h, w = img.shape[:2]
            return cv2.resize(img, (max(1, round(w * height / h)), height), interpolation=cv2.INTER_AREA)

        side = np.hstack([fit(frame.astype(np.uint8)), np.full((height, 4, 3), 80, np.uint8), fit(sil)])
        ok, buf = cv2.imencode(".jpg", side, [cv2.IMWRITE_JPEG_QUALITY, 80])
        return buf.tobytes() if ok else None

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


def make_eyes(kind: str = "render", *, frames_dir: str | Path | None = None, weights: str | Path | None = None,
              seed: int = 0, fps: float = 30.0, filter_cfg: FilterConfig = FilterConfig(),
              silhouette: Silhouetting = "threshold", threads: int | None = 1) -> Eyes:
    """Eyes by name (see the module docstring): "label", "render" (with `frames_dir`: real frames
    instead), "frames" (real frames from `frames_dir`) or "live". A `.onnx` weights file runs on
    onnxruntime and imports no torch (`hsi.vision.loader.load_classifier`). `threads` sets torch's
    (process-wide) or onnxruntime's (per-session) thread count; one thread is the fastest for
    batch-1 inference at 80 px here. `ValueError` with one line on a bad kind, folder or weights file."""
    if kind not in KINDS:
        raise ValueError(f"unknown eyes {kind!r}: use {', '.join(KINDS)}")
    if kind == "label":
        return LabelEyes(fps)
    if kind == "frames" and frames_dir is None:
        raise ValueError("frames eyes need a folder of silhouettes (frames_dir)")
    from hsi.vision.loader import load_classifier

    clf = load_classifier(weights, threads=threads)
    bank = FrameBank.from_folder(frames_dir, seed=seed, pre=clf.preprocess_cfg) if frames_dir is not None and kind != "live" else None
    return VisionEyes(clf, fps=fps, frames=bank, seed=seed, filter_cfg=filter_cfg, silhouette=silhouette)
