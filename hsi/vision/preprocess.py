"""The one silhouette pipeline shared by training, evaluation and live inference.

Paper, Section III-A: dataset frames (640x576) are centre-cropped to 570x570, camera frames
(640x480) to 480x480; both are scaled to 240x240, converted to greyscale, slightly blurred and
binary-thresholded. The model then sees that 240 px silhouette scaled to its input size.

    frame (H, W) or (H, W, 3) uint8 ──silhouette()──> (240, 240) uint8 in {0, 255}
                                    ──to_input()────> (S, S) float32 in [0, 1]

`BackgroundSubtractor` is the second way to get a silhouette from a camera: it remembers the
empty scene and keeps what differs from it (as the dataset's author did), then hands the
difference image to the same `silhouette()`.
"""

from __future__ import annotations

import cv2
import numpy as np

from hsi.vision.config import PreprocessConfig

_DEFAULT = PreprocessConfig()


def to_grey(frame: np.ndarray) -> np.ndarray:
    """(H, W), (H, W, 1), (H, W, 3) BGR or (H, W, 4) BGRA uint8 -> (H, W) uint8."""
    if not isinstance(frame, np.ndarray) or frame.size == 0:
        raise ValueError("expected a non-empty numpy image")
    if frame.dtype != np.uint8:
        if np.issubdtype(frame.dtype, np.floating) and frame.max(initial=0) <= 1.0:
            frame = frame * 255.0
        frame = np.clip(frame, 0, 255).astype(np.uint8)
    if frame.ndim == 2:
        return frame
    if frame.ndim == 3 and frame.shape[2] == 1:
        return frame[:, :, 0]
    if frame.ndim == 3 and frame.shape[2] == 3:
        return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    if frame.ndim == 3 and frame.shape[2] == 4:
        return cv2.cvtColor(frame, cv2.COLOR_BGRA2GRAY)
    raise ValueError(f"expected a greyscale or BGR image, got an array of shape {frame.shape}")


def centre_square(grey: np.ndarray, cfg: PreprocessConfig = _DEFAULT) -> np.ndarray:
    """Centre square crop: 570 px for a dataset frame (576x640), the shorter side otherwise."""
    h, w = grey.shape[:2]
    side = cfg.dataset_crop if (h, w) == tuple(cfg.dataset_shape) else min(h, w)
    y0, x0 = (h - side) // 2, (w - side) // 2
    return grey[y0 : y0 + side, x0 : x0 + side]


def binarize(grey: np.ndarray, cfg: PreprocessConfig = _DEFAULT) -> np.ndarray:
    """Blur then threshold a greyscale image: (H, W) uint8 -> (H, W) uint8 in {0, 255}."""
    k = cfg.blur_kernel
    blurred = cv2.GaussianBlur(grey, (k, k), 0) if k > 1 else grey
    if cfg.threshold is None:
        otsu, _ = cv2.threshold(blurred, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        level = max(otsu, cfg.min_threshold)
    else:
        level = cfg.threshold
    _, out = cv2.threshold(blurred, level, 255, cv2.THRESH_BINARY)
    return out


def silhouette(frame: np.ndarray, cfg: PreprocessConfig = _DEFAULT) -> np.ndarray:
    """Any frame -> (240, 240) uint8 silhouette in {0, 255} (white hand on black)."""
    square = centre_square(to_grey(frame), cfg)
    s = cfg.silhouette_size
    interp = cv2.INTER_AREA if square.shape[0] > s else cv2.INTER_LINEAR
    small = cv2.resize(square, (s, s), interpolation=interp)  # (240, 240)
    return binarize(small, cfg)


def to_input(sil: np.ndarray, size: int) -> np.ndarray:
    """(240, 240) uint8 silhouette -> (size, size) float32 in [0, 1] (area-averaged)."""
    if sil.shape[0] != size or sil.shape[1] != size:
        sil = cv2.resize(sil, (size, size), interpolation=cv2.INTER_AREA)
    return sil.astype(np.float32) * (1.0 / 255.0)


def preprocess(frame: np.ndarray, size: int, cfg: PreprocessConfig = _DEFAULT) -> np.ndarray:
    """Any frame -> model input (size, size) float32 in [0, 1]: `to_input(silhouette(frame))`."""
    return to_input(silhouette(frame, cfg), size)


class BackgroundSubtractor:
    """Silhouettes from a camera in front of any background: capture the empty scene first.

    `learn(frame)` averages empty-scene frames; `__call__(frame)` returns the 240 px silhouette of
    whatever differs from that background by more than `cfg.bg_diff_threshold` grey levels.
    """

    def __init__(self, cfg: PreprocessConfig = _DEFAULT) -> None:
        self.cfg = cfg
        self._bg: np.ndarray | None = None
        self._n = 0

    @property
    def ready(self) -> bool:
        return self._bg is not None

    def learn(self, frame: np.ndarray) -> None:
        grey = to_grey(frame).astype(np.float32)
        if self._bg is None or self._bg.shape != grey.shape:
            self._bg, self._n = grey, 1
        else:
            self._n += 1
            self._bg += (grey - self._bg) / self._n

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        if self._bg is None:
            raise RuntimeError("BackgroundSubtractor: call learn() on empty-scene frames first")
        grey = to_grey(frame)
        if grey.shape != self._bg.shape:
            raise ValueError(f"frame shape {grey.shape} differs from the background's {self._bg.shape}")
        diff = cv2.absdiff(grey.astype(np.float32), self._bg)
        k = self.cfg.blur_kernel
        diff = cv2.GaussianBlur(diff, (k, k), 0) if k > 1 else diff
        mask = np.where(diff > self.cfg.bg_diff_threshold, 255, 0).astype(np.uint8)
        # The mask is already binary; the fixed mid-level threshold keeps it so through silhouette().
        return silhouette(mask, self.cfg.model_copy(update={"threshold": 127}))
