"""Real silhouettes by label, played like video: the scripted hand's frames from a folder.

`FrameBank.from_folder(root)` reads every labelled image under ``root`` (subfolders named by label
or dataset-prefixed files); each time a label is shown again the bank starts at a random frame of
that class and walks forward through consecutive frames, with a short morph or slide as the
transition between labels. Used by the eyes (`hsi.vision.eyes`, kind ``frames``) and the
simulated robots' cameras (`hsi.nodes.onboard`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hsi import GESTURES
from hsi.sources import read_image
from hsi.vision.config import PreprocessConfig
from hsi.vision.dataset import DatasetError, Sample, list_samples, none_silhouette
from hsi.vision.preprocess import silhouette
from hsi.vision.render import morph
from hsi.vision.shapes import affine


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
