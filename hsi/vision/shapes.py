"""Operations on binary silhouettes shared by run time and training: move, thicken, morph, roughen.

The renderer (`hsi.vision.render`) and the frame bank of `hsi.vision.eyes` need them at run time;
the training augmentations (`hsi.vision.training.augment`) build on them. All functions take and
return (H, W) uint8 images in {0, 255}; randomness comes from an explicit `numpy.random.Generator`.
"""

from __future__ import annotations

import cv2
import numpy as np


def affine(sil: np.ndarray, *, scale: float, angle_deg: float, shift: tuple[float, float],
           anchor: tuple[float, float] | None = None) -> np.ndarray:
    """Scale and rotate about `anchor` (px; default: bottom centre of the silhouette's bounding
    box, i.e. roughly the wrist), then shift by (dx, dy) px."""
    h, w = sil.shape
    if anchor is None:
        ys, xs = np.nonzero(sil)
        anchor = (float(xs.mean()), float(ys.max())) if xs.size else (w / 2, h / 2)
    m = cv2.getRotationMatrix2D(anchor, angle_deg, scale)
    m[:, 2] += shift
    # Replicating the border continues an arm that leaves the frame instead of cutting it off.
    out = cv2.warpAffine(sil, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.where(out > 127, 255, 0).astype(np.uint8)


def thicken(sil: np.ndarray, px: int) -> np.ndarray:
    """Dilate (px > 0) or erode (px < 0) with an elliptic kernel: thicker or thinner fingers."""
    if px == 0:
        return sil
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * abs(px) + 1, 2 * abs(px) + 1))
    return cv2.dilate(sil, k) if px > 0 else cv2.erode(sil, k)


def smooth_noise(shape: tuple[int, int], rng: np.random.Generator, cell: int) -> np.ndarray:
    """Low-frequency noise in about [-1, 1]: random values on a coarse grid, cubic upsampling."""
    h, w = shape
    coarse = rng.standard_normal((max(2, h // cell + 2), max(2, w // cell + 2))).astype(np.float32)
    return cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)


def signed_distance(sil: np.ndarray) -> np.ndarray:
    """Signed distance (px) to the silhouette's edge: negative inside, positive outside."""
    fg = (sil > 127).astype(np.uint8)
    inside = cv2.distanceTransform(fg, cv2.DIST_L2, 3)
    outside = cv2.distanceTransform(1 - fg, cv2.DIST_L2, 3)
    return outside - inside


def morph(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """Shape morph from silhouette `a` (t=0) to `b` (t=1) through their signed distance fields."""
    sdf = (1.0 - t) * signed_distance(a) + t * signed_distance(b)
    return np.where(sdf < 0, 255, 0).astype(np.uint8)


def ragged(sil: np.ndarray, rng: np.random.Generator, *, amplitude_px: float = 3.0,
           holes: int = 3, specks: int = 3) -> np.ndarray:
    """A poor threshold: wobbly, ragged edges, small holes inside, small specks outside."""
    h, w = sil.shape
    sdf = signed_distance(sil)
    noise = smooth_noise((h, w), rng, cell=int(rng.integers(4, 12))) * amplitude_px
    noise += smooth_noise((h, w), rng, cell=2) * (amplitude_px * 0.3)
    out = np.where(sdf + noise < 0, 255, 0).astype(np.uint8)
    ys, xs = np.nonzero(out)
    for _ in range(int(rng.integers(0, holes + 1)) if xs.size else 0):
        i = int(rng.integers(xs.size))
        r = int(rng.integers(1, 5))
        cv2.ellipse(out, (int(xs[i]), int(ys[i])), (r, int(rng.integers(1, 5))), float(rng.uniform(0, 180)),
                    0, 360, 0, -1)
    for _ in range(int(rng.integers(0, specks + 1))):
        cv2.circle(out, (int(rng.integers(w)), int(rng.integers(h))), int(rng.integers(1, 3)), 255, -1)
    return out
