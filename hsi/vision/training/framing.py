"""A camera's framing of a silhouette: a dataset mask placed in a 4:3 frame as a webcam sees it.

`place(mask, Placement(...))` puts a mask of any pipeline (its arm leaving through the edge it
touches most, or cut at the wrist) into a 640x480 frame: the hand `height` of the frame's height,
anywhere, tilted, mirrored, and either with its arm running off the frame (continued straight
from where the mask cuts it) or ending mid-frame at a sleeve. Training draws placements from
`random_placement` (`hsi.vision.training.augment.other_pipeline`); the webcam bench
(`hsi.vision.training.webcam`) plays held-out frames placed this way as videos.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

SIZE = (480, 640)  # (H, W): a 4:3 webcam frame


@dataclass(frozen=True)
class Placement:
    height: float = 0.6  # the hand's height (fingertips to wrist) / the frame's height
    cx: float = 0.5  # the hand's centre, fraction of the frame's width
    cy: float = 0.5  # ... and of its height
    angle: float = 0.0  # tilt, degrees counter-clockwise
    sleeve: float | None = None  # None: the arm runs off the frame; else it ends this many hand widths below the wrist
    mirror: bool = False


def binary(img: np.ndarray) -> np.ndarray:
    """A grey or BGR mask -> (H, W) uint8 in {0, 255} (threshold at the middle grey)."""
    grey = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    return np.where(grey > 127, 255, 0).astype(np.uint8)


def arm_down(mask: np.ndarray) -> np.ndarray:
    """The mask turned by a multiple of 90 degrees so that the edge its hand touches most (where
    its arm, or its cut wrist, is) is the bottom."""
    fg = mask > 127
    contact = [fg[-1].sum(), fg[:, 0].sum(), fg[0].sum(), fg[:, -1].sum()]  # bottom, left, top, right
    k = int(np.argmax(contact)) if max(contact) > 0 else 0
    return np.ascontiguousarray(np.rot90(mask, k)) if k else mask


def _hand(mask: np.ndarray) -> tuple[int, float, float] | None:
    """(top row, hand width, centre x) of a mask whose arm leaves through the bottom."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    top, n = int(rows[0]), max(3, int(0.45 * (rows[-1] - rows[0] + 1)))
    band = mask[top : top + n] > 127
    widths = [np.ptp(np.flatnonzero(r)) + 1 for r in band if r.any()]
    cols = np.flatnonzero(band.any(axis=0))
    return top, float(np.percentile(widths, 85)), float(cols.mean())


def place(mask: np.ndarray, p: Placement, size: tuple[int, int] = SIZE) -> np.ndarray:
    """One mask (any size, white hand on black) -> a (H, W) uint8 camera frame in {0, 255}."""
    H, W = size
    m = arm_down(binary(mask))
    if p.mirror:
        m = np.ascontiguousarray(m[:, ::-1])
    hand = _hand(m)
    if hand is None:
        return np.zeros(size, np.uint8)
    top, width, cx = hand
    hand_h = max(1.0, min(1.3 * width, m.shape[0] - top))
    scale = p.height * H / hand_h
    # continue the arm straight down from the mask's last row, far enough to leave any frame
    extra = int(np.ceil(2.5 * max(H, W) / scale))
    m = np.vstack([m, np.repeat(m[-1:], extra, axis=0)])
    if p.sleeve is not None:  # the arm ends at a sleeve (or the hand is held up in front of the body)
        m[int(top + hand_h + p.sleeve * width) :] = 0
    centre = (cx, top + hand_h / 2)
    M = cv2.getRotationMatrix2D(centre, p.angle, scale)
    M[:, 2] += (p.cx * W - centre[0], p.cy * H - centre[1])
    out = cv2.warpAffine(m, M, (W, H), flags=cv2.INTER_LINEAR, borderValue=0)
    return np.where(out > 127, 255, 0).astype(np.uint8)


def random_placement(rng: np.random.Generator, *, sleeve_p: float = 0.5, max_angle: float = 45.0,
                     height: tuple[float, float] = (0.25, 0.9)) -> Placement:
    """A camera's view of a hand: any size in `height`, anywhere it fits, tilted, half of the
    time with the arm ending mid-frame."""
    h = float(rng.uniform(*height))
    margin = min(0.5, 0.55 * h + 0.03)
    cy = float(rng.uniform(margin, max(margin, 1.0 - 0.45 * h)))
    cx = float(rng.uniform(0.2, 0.8))
    sleeve = float(rng.uniform(0.2, 1.5)) if rng.random() < sleeve_p else None
    return Placement(h, cx, cy, float(rng.uniform(-max_angle, max_angle)), sleeve, bool(rng.random() < 0.5))
