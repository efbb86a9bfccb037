"""Augmentation of 240 px binary silhouettes: the paper's fixed set and a second user's hand.

Paper (Section III-A): each image and its horizontal mirror, each also rotated 90 degrees
clockwise, 90 degrees counter-clockwise and flipped upside down: seven new images per original
(`paper_variants`). A second user, with another camera, brings what the single-person dataset
lacks: another scale and position of the hand, small rotations, thicker or thinner fingers,
ragged edges and holes from a poor threshold, the arm cut at another height (`random_augment`).

All functions take and return (H, W) uint8 images in {0, 255}; randomness comes from an explicit
`numpy.random.Generator`.
"""

from __future__ import annotations

import cv2
import numpy as np

from hsi.vision.config import AugmentConfig


def paper_variants(sil: np.ndarray) -> list[np.ndarray]:
    """The seven new images of the paper's augmentation (the original itself not included)."""
    mirror = sil[:, ::-1]
    out = [mirror]
    for img in (sil, mirror):
        out.append(np.rot90(img, k=-1))  # 90 degrees clockwise
        out.append(np.rot90(img, k=1))  # 90 degrees counter-clockwise
        out.append(img[::-1, :])  # upside down
    return [np.ascontiguousarray(x) for x in out]


def dihedral(sil: np.ndarray, index: int) -> np.ndarray:
    """`index` 0 = the original, 1..7 = `paper_variants(sil)[index - 1]`."""
    return sil if index == 0 else paper_variants(sil)[index - 1]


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


def morph(sil: np.ndarray, px: int) -> np.ndarray:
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


def wrist_cut(sil: np.ndarray, fraction: float) -> np.ndarray:
    """Blank the bottom `fraction` of the silhouette's bounding box (the arm cut higher up)."""
    ys = np.nonzero(sil.any(axis=1))[0]
    if ys.size == 0:
        return sil
    top, bottom = int(ys.min()), int(ys.max())
    cut = int(round(bottom - fraction * (bottom - top)))
    out = sil.copy()
    out[cut + 1 :, :] = 0
    return out


def random_augment(sil: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig) -> np.ndarray:
    """One random draw of every augmentation of `cfg` on a (240, 240) silhouette."""
    out = sil
    if rng.random() < 0.5:
        out = out[:, ::-1]
    if rng.random() < cfg.dihedral_p:
        out = [np.rot90(out, -1), np.rot90(out, 1), out[::-1, :]][int(rng.integers(3))]
    out = np.ascontiguousarray(out)
    if rng.random() < cfg.wrist_cut_p:
        out = wrist_cut(out, float(rng.uniform(0.05, 0.3)))
    h, w = out.shape
    s = float(rng.uniform(*cfg.scale))
    # Keep the shift modest when the hand gets larger, so the fingers stay in view.
    shift = cfg.shift * w * min(1.0, 1.0 / s)
    out = affine(out, scale=s, angle_deg=float(rng.uniform(-cfg.rotate_deg, cfg.rotate_deg)),
                 shift=(float(rng.uniform(-shift, shift)), float(rng.uniform(-shift, shift * 0.5))))
    if rng.random() < cfg.morph_p and cfg.morph_max_px > 0:
        px = int(rng.integers(1, cfg.morph_max_px + 1))
        out = morph(out, px if rng.random() < 0.5 else -max(1, px // 2))
    if rng.random() < cfg.ragged_p:
        out = ragged(out, rng, amplitude_px=float(rng.uniform(1.0, 3.5)))
    return out
