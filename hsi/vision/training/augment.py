"""Augmentation of 240 px binary silhouettes: the paper's fixed set and a second user's hand.

Paper (Section III-A): each image and its horizontal mirror, each also rotated 90 degrees
clockwise, 90 degrees counter-clockwise and flipped upside down: seven new images per original
(`paper_variants`). A second user, with another camera, brings what the single-person dataset
lacks: another scale and position of the hand, small rotations, thicker or thinner fingers,
ragged edges and holes from a poor threshold, the arm cut at another height (`random_augment`).

The geometric operations live in `hsi.vision.shapes` (run time needs them too). All functions
take and return (H, W) uint8 images in {0, 255}; randomness comes from an explicit
`numpy.random.Generator`.
"""

from __future__ import annotations

import cv2
import numpy as np

from hsi.vision.config import AugmentConfig
from hsi.vision.shapes import affine, ragged, thicken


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
        out = thicken(out, px if rng.random() < 0.5 else -max(1, px // 2))
    if rng.random() < cfg.ragged_p:
        out = ragged(out, rng, amplitude_px=float(rng.uniform(1.0, 3.5)))
    return out
