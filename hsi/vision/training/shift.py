"""Shift suites: held-out frames as other people's cameras and silhouette pipelines would give them.

Our tool for judging a model on hands and pipelines we do not have; never used for training.
Each suite turns raw held-out frames (the dataset's white hand on black, arm out of the bottom
edge) into *frames* that another capture pipeline could produce, of whatever size that pipeline
writes; the classifier under test then runs its own preprocessing on them, so the suites judge a
model together with its pipeline, and old and new pipelines alike.

| suite | imitates |
|---|---|
| `clean` | the frames as they are |
| `bg_elim` | a background-elimination pipeline: a region of interest the hand fills, entering from the bottom edge, holes where the background model failed (fists and palms), 100x89 masks, sometimes scaled up blocky |
| `skin_mask` | a skin-colour mask: 200x200, grey skin texture or a speckled binary mask, shadows as holes, skin-coloured specks outside |
| `other_edge` | the arm entering from the left, right or top edge (camera beside or above the hand), 640x480 |
| `scale` | the hand from a quarter of a 640x480 frame's height to all of it, anywhere along the bottom edge |
| `speckle` | a poor threshold: ragged edges, small holes, specks |
| `low_res` | a low-resolution mask (longer side 48..120 px) scaled back up with blocky edges |

`abstain_suite` builds frames that must give no command: no hand (black, noise, a stray blob),
two hands, a hand half out of the frame. `rendered_suite` renders hands of anatomies never trained
on (`hsi.vision.render.UNSEEN_ANATOMY`). Everything is seeded: the same call gives the same frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import cv2
import numpy as np

from hsi import GESTURES
from hsi.vision.dataset import Sample
from hsi.sources import read_image
from hsi.vision.shapes import ragged, smooth_noise
from hsi.vision.training.framing import binary

Frame = np.ndarray


@dataclass
class Suite:
    """Frames (any sizes, uint8) with their true labels."""

    name: str
    frames: list[Frame]
    labels: list[str]


def raw_mask(frame: Frame) -> np.ndarray:
    """A dataset frame (near-binary JPEG, grey or BGR) -> (H, W) uint8 in {0, 255}."""
    return binary(frame)


def _fg_box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """(x0, y0, x1, y1) of the foreground, exclusive ends; None when empty."""
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return None
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


def _crop(mask: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """Crop with black padding where the window leaves the image."""
    h, w = mask.shape
    out = np.zeros((y1 - y0, x1 - x0), np.uint8)
    sx0, sy0, sx1, sy1 = max(0, x0), max(0, y0), min(w, x1), min(h, y1)
    if sx1 > sx0 and sy1 > sy0:
        out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = mask[sy0:sy1, sx0:sx1]
    return out


def _hand_width(mask: np.ndarray, y0: int, rows: int) -> float:
    """Width of the silhouette's widest rows among the `rows` under its top: the hand's width,
    whatever the arm below does (a measure independent of any pipeline under test)."""
    widths = [np.ptp(np.nonzero(r)[0]) + 1 for r in mask[y0 : y0 + rows] if r.any()]
    return float(np.percentile(widths, 90)) if widths else 1.0


def _holes(mask: np.ndarray, rng: np.random.Generator, fraction: float, cell: int) -> np.ndarray:
    """Irregular dark holes covering about `fraction` of the foreground, mostly inside it."""
    fg = mask > 127
    if not fg.any() or fraction <= 0:
        return mask
    inner = cv2.erode(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))) > 127
    field = smooth_noise(mask.shape, rng, cell=cell)
    vals = field[inner] if inner.any() else field[fg]
    level = np.quantile(vals, 1.0 - fraction)
    out = mask.copy()
    out[(field > level) & inner] = 0
    return out


def _specks(mask: np.ndarray, rng: np.random.Generator, n: int, max_r: int, value: int) -> np.ndarray:
    out = mask.copy()
    h, w = mask.shape
    for _ in range(n):
        cv2.circle(out, (int(rng.integers(w)), int(rng.integers(h))), int(rng.integers(1, max_r + 1)), value, -1)
    return out


def _binary(img: np.ndarray) -> np.ndarray:
    return np.where(img > 127, 255, 0).astype(np.uint8)


def bg_elim(mask: np.ndarray, rng: np.random.Generator) -> Frame:
    """A 100x89 background-elimination mask: the hand fills the region, the arm leaves through
    the bottom edge just under the wrist, holes where the skin matched the background."""
    box = _fg_box(mask)
    if box is None:
        return cv2.resize(mask, (100, 89), interpolation=cv2.INTER_AREA)
    x0, y0, x1, y1 = box
    hw = _hand_width(mask, y0, max(8, int((y1 - y0) * 0.45)))
    # region height: the hand and a little wrist (1.2..1.7 hand widths), top just above the fingers
    rh = int(hw * rng.uniform(1.2, 1.7))
    rw = int(rh * 100 / 89 * rng.uniform(0.85, 1.0))
    top = y0 - int(rh * rng.uniform(0.0, 0.08))
    rh = min(rh, mask.shape[0] - top)  # the region ends at the latest where the frame does
    cx = float(np.nonzero(mask[y0 : y0 + rh].any(axis=0))[0].mean()) + rng.uniform(-0.08, 0.08) * rw
    roi = _crop(mask, int(cx - rw / 2), top, int(cx - rw / 2) + rw, top + rh)
    roi = _binary(cv2.GaussianBlur(roi, (7, 7), 0))
    holes = rng.uniform(0.04, 0.15) if rng.random() < 0.6 else rng.uniform(0.0, 0.03)
    roi = _holes(roi, rng, float(holes), cell=int(rng.integers(max(6, rh // 10), max(8, rh // 4))))
    small = cv2.resize(roi, (100, 89), interpolation=cv2.INTER_AREA)
    if rng.random() < 0.7:
        small = _binary(small)
    if rng.random() < 0.4:  # a user looking at it scaled up, blocky
        k = int(rng.integers(2, 5))
        small = cv2.resize(small, (100 * k, 89 * k), interpolation=cv2.INTER_NEAREST)
    return small


def skin_mask(mask: np.ndarray, rng: np.random.Generator) -> Frame:
    """A 200x200 skin-colour mask around the hand: grey skin texture (dark creases, shadows) or a
    speckled binary mask; skin-coloured specks in the background."""
    box = _fg_box(mask)
    if box is None:
        return np.zeros((200, 200), np.uint8)
    x0, y0, x1, y1 = box
    hw = _hand_width(mask, y0, max(8, int((y1 - y0) * 0.45)))
    side = int(hw * rng.uniform(1.6, 2.4))
    cx = float(np.nonzero(mask[y0 : y0 + side].any(axis=0))[0].mean()) + rng.uniform(-0.1, 0.1) * side
    top = y0 - int(side * rng.uniform(0.05, 0.2))
    roi = cv2.resize(_crop(mask, int(cx - side / 2), top, int(cx - side / 2) + side, top + side), (200, 200),
                     interpolation=cv2.INTER_AREA)
    roi = ragged(_binary(roi), rng, amplitude_px=float(rng.uniform(0.5, 2.0)), holes=6, specks=0)
    roi = _holes(roi, rng, float(rng.uniform(0.0, 0.06)), cell=int(rng.integers(5, 12)))
    fg = roi > 127
    if rng.random() < 0.5:  # grey skin texture on black
        tex = 175 + 45 * smooth_noise(roi.shape, rng, cell=int(rng.integers(10, 30)))
        tex += 20 * rng.standard_normal(roi.shape)
        out = np.where(fg, np.clip(tex, 60, 255), 0).astype(np.uint8)
        for _ in range(int(rng.integers(2, 6))):  # creases
            p = rng.integers(40, 160, 2)
            q = p + rng.integers(-30, 31, 2)
            cv2.line(out, tuple(int(v) for v in p), tuple(int(v) for v in q), int(rng.integers(20, 70)), 1)
        out = _specks(out, rng, int(rng.integers(0, 12)), 3, int(rng.integers(120, 220)))
        return cv2.cvtColor(out, cv2.COLOR_GRAY2BGR)
    out = _specks(roi, rng, int(rng.integers(3, 25)), 2, 0)  # pepper inside
    out[~fg] = 0
    return _specks(out, rng, int(rng.integers(0, 15)), 3, 255)


def _place(mask: np.ndarray, height_frac: float, rng: np.random.Generator, size=(480, 640)) -> Frame:
    """The silhouette scaled so that its visible part is `height_frac` of the frame's height, its
    arm still leaving through the bottom edge, at a random position along it."""
    H, W = size
    box = _fg_box(mask)
    if box is None:
        return np.zeros(size, np.uint8)
    x0, y0, x1, y1 = box
    s = height_frac * H / max(1, mask.shape[0] - y0)
    small = cv2.resize(mask[y0:, :], None, fx=s, fy=s, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    small = _binary(small)
    fx0, fx1 = int(x0 * s), int(x1 * s)
    if small.shape[0] > H:
        small = small[:H]
    cx = rng.uniform(0.2, 0.8) * W
    left = int(cx - (fx0 + fx1) / 2)
    out = np.zeros(size, np.uint8)
    sx0, dx0 = max(0, -left), max(0, left)
    n = min(small.shape[1] - sx0, W - dx0)
    if n > 0:
        out[H - small.shape[0] :, dx0 : dx0 + n] = small[:, sx0 : sx0 + n]
    return out


def other_edge(mask: np.ndarray, rng: np.random.Generator) -> Frame:
    """The arm enters from the left, right or top edge (sometimes a left hand), 640x480."""
    m = mask[:, ::-1] if rng.random() < 0.5 else mask
    k = int(rng.integers(1, 4))  # 1: arm from the right, 2: from the top, 3: from the left
    placed = _place(m, float(rng.uniform(0.5, 0.95)), rng, size=(480, 480) if k != 2 else (480, 640))
    rot = np.ascontiguousarray(np.rot90(placed, k))
    if rot.shape != (480, 640):  # 480x480 rotated: widen with black on the side away from the arm
        pad = np.zeros((480, 160), np.uint8)
        rot = np.hstack([rot, pad]) if k == 3 else np.hstack([pad, rot])
    return rot


def scale(mask: np.ndarray, rng: np.random.Generator) -> Frame:
    """A quarter of the frame's height to all of it, 640x480."""
    return _place(mask, float(rng.uniform(0.25, 1.0)), rng)


def speckle(mask: np.ndarray, rng: np.random.Generator) -> Frame:
    out = ragged(mask, rng, amplitude_px=float(rng.uniform(2.0, 6.0)), holes=12, specks=0)
    out = _holes(out, rng, float(rng.uniform(0.0, 0.05)), cell=int(rng.integers(8, 20)))
    return _specks(out, rng, int(rng.integers(5, 40)), 5, 255)


def low_res(mask: np.ndarray, rng: np.random.Generator) -> Frame:
    h, w = mask.shape
    side = int(rng.integers(48, 121))
    f = side / max(h, w)
    small = _binary(cv2.resize(mask, (max(2, int(w * f)), max(2, int(h * f))), interpolation=cv2.INTER_AREA))
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_NEAREST)


PERTURBATIONS: dict[str, Callable[[np.ndarray, np.random.Generator], Frame]] = {
    "clean": lambda m, rng: m,
    "bg_elim": bg_elim,
    "skin_mask": skin_mask,
    "other_edge": other_edge,
    "scale": scale,
    "speckle": speckle,
    "low_res": low_res,
}


def real_suites(samples: list[Sample], seed: int = 7, names: list[str] | None = None) -> list[Suite]:
    """Every perturbation of `PERTURBATIONS` (or `names`) applied once to each of `samples`."""
    masks = [raw_mask(read_image(s.path)) for s in samples]
    labels = [s.label for s in samples]
    out = []
    for name in names or list(PERTURBATIONS):
        rng = np.random.default_rng([seed, list(PERTURBATIONS).index(name)])  # a suite is the same alone or with others
        fn = PERTURBATIONS[name]
        out.append(Suite(name, [fn(m, rng) for m in masks], list(labels)))
    return out


def _half_out(mask: np.ndarray, rng: np.random.Generator) -> Frame:
    """The hand slid down or sideways until only 35..60 % of its height is still in the frame."""
    box = _fg_box(mask)
    if box is None:
        return mask
    x0, y0, x1, y1 = box
    hw = _hand_width(mask, y0, max(8, int((y1 - y0) * 0.45)))
    hand_h = 1.3 * hw  # fingers to wrist, about
    keep = rng.uniform(0.35, 0.6) * hand_h
    h, w = mask.shape
    out = np.zeros_like(mask)
    top = h - int(keep)  # the hand's top row moves there
    part = mask[y0 : y0 + int(keep)]
    out[top : top + part.shape[0]] = part
    if rng.random() < 0.5:  # out through a side instead
        out = np.ascontiguousarray(np.rot90(out, 1 if rng.random() < 0.5 else -1))
    return out


def _two_hands(a: np.ndarray, b: np.ndarray) -> Frame:
    """Two silhouettes side by side in one 640x480 frame, each arm leaving through the bottom."""
    out = np.zeros((480, 640), np.uint8)
    for i, m in enumerate((a, b)):
        half = cv2.resize(m, (320, 288), interpolation=cv2.INTER_AREA)
        out[480 - 288 :, 320 * i : 320 * (i + 1)] = _binary(half)
    return out


def _stray(rng: np.random.Generator) -> Frame:
    """No hand, something else: black, dark noise, a large blob (a head, a sleeve), stripes."""
    kind = int(rng.integers(4))
    if kind == 0:
        return np.zeros((480, 640), np.uint8)
    if kind == 1:
        return np.clip(rng.normal(rng.uniform(0, 40), rng.uniform(5, 40), (480, 640)), 0, 255).astype(np.uint8)
    out = np.zeros((480, 640), np.uint8)
    if kind == 2:
        c = (int(rng.integers(150, 490)), int(rng.integers(120, 360)))
        cv2.ellipse(out, c, (int(rng.integers(80, 160)), int(rng.integers(100, 200))), float(rng.uniform(0, 180)),
                    0, 360, 255, -1)
    else:
        for _ in range(int(rng.integers(2, 5))):
            x = int(rng.integers(0, 600))
            cv2.rectangle(out, (x, 0), (x + int(rng.integers(10, 60)), 479), 255, -1)
    return out


def abstain_suite(samples: list[Sample], seed: int = 11, n_stray: int = 60) -> dict[str, Suite]:
    """Frames that must not become a command: {"half_out", "two_hands", "no_hand"}; label "None"."""
    rng = np.random.default_rng(seed)
    masks = [raw_mask(read_image(s.path)) for s in samples]
    half = [_half_out(m, rng) for m in masks]
    order = rng.permutation(len(masks))
    two = [_two_hands(masks[i], masks[j]) for i, j in zip(order[::2], order[1::2])]
    stray = [_stray(rng) for _ in range(n_stray)]
    return {name: Suite(name, fr, ["None"] * len(fr))
            for name, fr in (("half_out", half), ("two_hands", two), ("no_hand", stray))}


def rendered_suite(n_per_class: int = 40, seed: int = 31) -> Suite:
    """Hands of anatomies never trained on, in 640x480 camera frames at random scale and edge."""
    from hsi.vision.render import UNSEEN_ANATOMY, render_frame

    rng = np.random.default_rng(seed)
    frames, labels = [], []
    for g in GESTURES[:-1]:
        for _ in range(n_per_class):
            frames.append(render_frame(g, rng, anatomy=UNSEEN_ANATOMY.sample(rng)))
            labels.append(g)
    return Suite("rendered_unseen_anatomy", frames, labels)
