"""Augmentation: the paper's fixed set, and what other people and other capture pipelines bring.

Paper (Section III-A): each image and its horizontal mirror, each also rotated 90 degrees
clockwise, 90 degrees counter-clockwise and flipped upside down: seven new images per original
(`paper_variants`).

`other_pipeline` turns one of our masks into a *frame* such as another camera and silhouette
pipeline could deliver, which then goes through the shared preprocessing like any frame:

- framing: the hand small in a wide frame, or filling a tight region of interest with the arm
  cut just under the wrist, or the arm already cut (a floating hand); a webcam's 640x480 frame
  with the hand anywhere, tilted up to 45 degrees, its arm off the frame or ending mid-frame at a
  sleeve (`hsi.vision.training.framing`); the arm from another edge
  (the pipeline turns it back, but not perfectly); a left hand; a small tilt;
- the mask: low resolution scaled up blocky, thicker or thinner fingers, ragged edges, holes of
  every size where a background model or a skin detector failed, specks, grey skin texture.

Rendered hands of varied anatomy (`hsi.vision.render.TRAIN_ANATOMY`: finger length and width,
spread, thumb angle, wrist width) add what the dataset's single person cannot: spread palms,
long or stubby fingers. These augmentations are written independently of the evaluation suites of
`hsi.vision.training.shift`, but by the same hand and from the same reports: the suites' figures
are therefore an optimistic guide; real hands of other people are the judge.

Every function takes (H, W) uint8 images in {0, 255} (frames may come out grey or BGR) and an
explicit `numpy.random.Generator`.
"""

from __future__ import annotations

import cv2
import numpy as np

from hsi.vision.config import AugmentConfig
from hsi.vision.training.framing import binary, place, random_placement  # noqa: F401 (binary: used here, re-exported)
from hsi.vision.shapes import affine, ragged, smooth_noise, thicken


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


def _top_and_width(mask: np.ndarray) -> tuple[int, float, float] | None:
    """(top row, hand width, hand centre x) of a silhouette whose arm leaves through the bottom:
    the widest rows in the upper 40 % of its height."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    top, n = int(rows[0]), max(4, int(0.4 * (rows[-1] - rows[0] + 1)))
    band = mask[top : top + n] > 127
    cols = np.flatnonzero(band.any(axis=0))
    widths = [np.ptp(np.flatnonzero(r)) + 1 for r in band if r.any()]
    return top, float(np.percentile(widths, 85)), float(cols.mean())


def _window(mask: np.ndarray, x0: int, y0: int, w: int, h: int) -> np.ndarray:
    """`mask[y0:y0+h, x0:x0+w]`, black where the window leaves the mask."""
    H, W = mask.shape
    out = np.zeros((h, w), np.uint8)
    sx0, sy0, sx1, sy1 = max(0, x0), max(0, y0), min(W, x0 + w), min(H, y0 + h)
    if sx1 > sx0 and sy1 > sy0:
        out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = mask[sy0:sy1, sx0:sx1]
    return out


def tight_roi(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A region of interest the hand fills: from just above the fingertips to `1.1..1.9` hand
    widths below, aspect 0.75..1.35, the arm cut by its bottom edge."""
    tw = _top_and_width(mask)
    if tw is None:
        return mask
    top, width, cx = tw
    h = max(8, int(width * rng.uniform(1.1, 1.9)))
    w = max(8, int(h * rng.uniform(0.75, 1.35)))
    y0 = top - int(h * rng.uniform(0.0, 0.12))
    h = min(h, mask.shape[0] - y0)  # the region never reaches past the arm's edge
    x0 = int(cx - w / 2 + rng.uniform(-0.12, 0.12) * w)
    return _window(mask, x0, y0, w, h)


def in_frame(mask: np.ndarray, rng: np.random.Generator, visible: tuple[float, float] = (0.2, 1.0)) -> np.ndarray:
    """The silhouette in a frame of random aspect, scaled so that what is in view (fingertips to
    the bottom edge) is `visible` of its height, the arm leaving through the bottom edge."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return mask
    H = int(rng.choice([240, 288, 320]))
    W = int(H * rng.choice([4 / 3, 16 / 9, 1.0, 100 / 89, 0.8]))
    top = int(rows[0])
    s = float(rng.uniform(*visible)) * H / max(1, mask.shape[0] - top)
    part = mask[top:]
    small = binary(cv2.resize(part, (max(1, int(part.shape[1] * s)), max(1, int(part.shape[0] * s))),
                              interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR))[:H]
    cols = np.flatnonzero(small.any(axis=0))
    cx = float(cols.mean()) if cols.size else small.shape[1] / 2
    left = int(rng.uniform(0.15, 0.85) * W - cx)
    out = np.zeros((H, W), np.uint8)
    sx0, dx0 = max(0, -left), max(0, left)
    n = min(small.shape[1] - sx0, W - dx0)
    if n > 0:
        out[H - small.shape[0] :, dx0 : dx0 + n] = small[:, sx0 : sx0 + n]
    return out


def holes(mask: np.ndarray, rng: np.random.Generator, fraction: float) -> np.ndarray:
    """Dark holes over about `fraction` of the silhouette (one blob or many, any size)."""
    fg = mask > 127
    if not fg.any() or fraction <= 0:
        return mask
    cell = int(rng.integers(3, max(4, min(mask.shape) // 6)))
    field = smooth_noise(mask.shape, rng, cell=cell)
    level = np.quantile(field[fg], 1.0 - fraction)
    out = mask.copy()
    out[(field > level) & fg] = 0
    return out


def specks(mask: np.ndarray, rng: np.random.Generator, n: int, value: int) -> np.ndarray:
    """`n` small discs of `value` scattered over the frame (speckle outside, pepper inside)."""
    out = mask.copy()
    h, w = mask.shape
    r_max = max(1, min(h, w) // 80)
    for _ in range(n):
        cv2.circle(out, (int(rng.integers(w)), int(rng.integers(h))), int(rng.integers(1, r_max + 2)), value, -1)
    return out


def low_res(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A mask made at 36..140 px (longer side), returned at that size or scaled up blocky."""
    h, w = mask.shape
    f = float(rng.integers(36, 141)) / max(h, w)
    small = cv2.resize(mask, (max(2, round(w * f)), max(2, round(h * f))), interpolation=cv2.INTER_AREA)
    if rng.random() < 0.7:
        small = binary(small)
    if rng.random() < 0.5:
        return small
    k = int(rng.integers(2, 6))
    return cv2.resize(small, (small.shape[1] * k, small.shape[0] * k), interpolation=cv2.INTER_NEAREST)


def skin_texture(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The hand as grey skin on a dark, noisy background (a skin-colour mask saved in grey)."""
    fg = mask > 127
    tex = rng.uniform(120, 210) + rng.uniform(15, 60) * smooth_noise(mask.shape, rng, cell=int(rng.integers(6, 30)))
    tex += rng.uniform(0, 25) * rng.standard_normal(mask.shape)
    bg = np.clip(rng.normal(rng.uniform(0, 25), rng.uniform(0, 15), mask.shape), 0, 255)
    return np.where(fg, np.clip(tex, 70, 255), bg).astype(np.uint8)


def other_pipeline(mask: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig) -> np.ndarray:
    """One random draw of another camera and silhouette pipeline on a (H, W) mask whose arm leaves
    through the bottom edge (a dataset frame's mask); returns a frame for the shared pipeline."""
    out = mask[:, ::-1] if rng.random() < 0.5 else mask
    if rng.random() < cfg.wrist_cut_p:
        out = wrist_cut(out, float(rng.uniform(0.2, 0.6)))
    if cfg.rotate_deg > 0:
        out = affine(out, scale=1.0, angle_deg=float(rng.uniform(-cfg.rotate_deg, cfg.rotate_deg)), shift=(0.0, 0.0))
    u = rng.random()
    if u < cfg.tight_p:
        out = tight_roi(out, rng)
    elif u < cfg.tight_p + cfg.frame_p:
        out = in_frame(out, rng)
    elif u < cfg.tight_p + cfg.frame_p + cfg.camera_p:
        out = place(out, random_placement(rng, max_angle=cfg.camera_rotate_deg, height=(0.2, 1.0)))
    if rng.random() < cfg.edge_p:  # the arm from the left, the top or the right
        out = np.ascontiguousarray(np.rot90(out, int(rng.integers(1, 4))))
    if rng.random() < cfg.morph_p:
        px = max(1, round(min(out.shape) * float(rng.uniform(0.005, 0.025))))
        out = thicken(out, px if rng.random() < 0.5 else -px)
    if rng.random() < cfg.ragged_p:
        out = ragged(out, rng, amplitude_px=float(rng.uniform(0.5, 3.0)) * max(1.0, min(out.shape) / 240), holes=4, specks=3)
    if rng.random() < cfg.holes_p:
        out = holes(out, rng, float(rng.uniform(0.01, 0.2)))
    if rng.random() < cfg.speckle_p:
        out = specks(out, rng, int(rng.integers(1, 30)), 255)
        out = specks(out, rng, int(rng.integers(0, 30)), 0)
    if rng.random() < cfg.low_res_p:
        out = low_res(out, rng)
    if rng.random() < cfg.texture_p:
        out = skin_texture(binary(out) if out.dtype == np.uint8 else out, rng)
    return out


def partial(mask: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """The hand sliding out through the bottom edge: (frame, share of the hand still in view),
    the hand's height taken as 1.3 hand widths from its fingertips."""
    tw = _top_and_width(mask)
    if tw is None:
        return mask, 0.0
    top, width, _ = tw
    hand_h = 1.3 * width
    visible = float(rng.uniform(0.0, 1.0))
    shift = int(mask.shape[0] - top - visible * hand_h)
    out = np.zeros_like(mask)
    if shift < mask.shape[0]:
        out[max(0, shift):] = mask[: mask.shape[0] - max(0, shift)]
    return out, visible


def none_frame(rng: np.random.Generator) -> np.ndarray:
    """A frame without a hand: black, dark noise, or one or two irregular blobs (a sleeve, a
    face, a lamp); at a random camera size."""
    h = int(rng.choice([120, 240, 288]))
    w = int(h * rng.choice([4 / 3, 1.0, 16 / 9]))
    kind = rng.random()
    if kind < 0.25:
        return np.zeros((h, w), np.uint8)
    if kind < 0.55:
        return np.clip(rng.normal(rng.uniform(0, 40), rng.uniform(3, 50), (h, w)), 0, 255).astype(np.uint8)
    field = smooth_noise((h, w), rng, cell=int(rng.integers(max(4, h // 8), max(6, h // 2))))
    return binary((field > np.quantile(field, 1.0 - rng.uniform(0.05, 0.4))).astype(np.uint8) * 255)
