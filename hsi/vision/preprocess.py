"""The one silhouette pipeline shared by training, evaluation and live inference: find the hand.

    frame (H, W) or (H, W, 3) uint8 ──binarize_frame()──> mask, longer side `work_size`, {0, 255}
                                    ──normalise()───────> (240, 240) hand-centred silhouette + HandGeometry
                                    ──to_input()────────> (S, S) float32 in [0, 1]

`silhouette(frame)` and `preprocess(frame, S)` chain them; the classifier and every training
sample go through exactly this code, so the model sees at run time what it saw in training.

1. Mask (paper, Section III-A): greyscale, scaled so that the longer side is `work_size` px (a
   low-resolution mask is scaled up smoothly here), 5x5 Gaussian blur, Otsu's threshold with a
   floor (a dark, noisy, empty frame stays black). No centre crop: the hand may be anywhere.
2. The hand: the largest connected component; every other component (speckle, a second blob)
   is dropped but its size is recorded for the reject rule. No component of at least
   `min_hand_area` of the frame: no hand, a black silhouette.
3. Holes: judged by their area relative to the palm (r², r = the radius of the largest disc
   inside the hand, from the distance transform): holes under `hole_fill` r² are filled (a
   background model's or a skin mask's failures), larger ones kept (the `Ok` ring encloses
   about 0.5..2 r²).
4. Orientation: the arm enters where the hand touches a frame edge most; a hand that touches no
   edge (the arm ends mid-frame at a sleeve, or the hand is held up in front of the body) has its
   arm at the blunt end of its long axis (cut straight across, where fingers taper). The mask is
   turned about the hand's centroid until the arm points down within `arm_tilt_keep` degrees,
   as in the dataset; any angle, so a hand tilted by 45 degrees comes out upright.
5. Forearm: cut across the arm `forearm_keep` palm radii beyond the palm centre. A compact hand
   touching no edge (a fist cut at the wrist) is neither turned nor cut.
6. Crop: the hand's bounding box padded to a square (the arm's cut on the bottom edge, `margin`
   elsewhere), scaled to 240 x 240 and thresholded again.

`BackgroundSubtractor` is the second way to get a mask from a camera: it remembers the empty
scene and keeps what differs from it (as the dataset's author did), then normalises the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hsi.vision.config import PreprocessConfig

_DEFAULT = PreprocessConfig()
EDGES = ("bottom", "left", "top", "right")  # np.rot90(mask, k) brings EDGES[k] to the bottom


@dataclass(frozen=True)
class HandGeometry:
    """What the pipeline found in a frame; the reject rule reads it.

    `found` False means no component reached `min_hand_area` (the silhouette is black).
    Lengths are in palm radii, areas in fractions, so they do not depend on the frame's size."""

    found: bool
    area: float = 0.0  # hand component / frame area (before the forearm cut)
    second: float = 0.0  # second-largest component / hand component (0 = nothing else)
    edge: str | None = None  # where the arm enters (None: the hand touches no edge)
    edges_touched: int = 0  # frame edges the hand touches (with more than a speck)
    edge_gap: float = 0.0  # palm centre to the entry edge, in palm radii (1 = the palm is cut by it)
    radius_px: float = 0.0  # palm radius in mask pixels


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


def reduce(frame: np.ndarray, cfg: PreprocessConfig = _DEFAULT) -> np.ndarray:
    """Halve a frame (area average, OpenCV's fast path) until one more halving would take its
    longer side under `work_size`. Idempotent: training caches reduced dataset frames."""
    if not isinstance(frame, np.ndarray) or frame.size == 0:
        raise ValueError("expected a non-empty numpy image")
    while max(frame.shape[:2]) >= 2 * cfg.work_size:
        frame = cv2.resize(frame, (frame.shape[1] // 2, frame.shape[0] // 2), interpolation=cv2.INTER_AREA)
    return frame


def binarize_frame(frame: np.ndarray, cfg: PreprocessConfig = _DEFAULT) -> np.ndarray:
    """Any frame -> binary mask, its longer side in [`work_size`, 2 `work_size`) px (aspect kept).

    A large frame is halved (`reduce`); a small one is scaled up by an integer factor with linear
    interpolation, so that a blocky low-resolution mask comes out with smooth edges after the blur."""
    grey = to_grey(reduce(frame, cfg))
    h, w = grey.shape
    if max(h, w) < cfg.work_size:
        f = -(-cfg.work_size // max(h, w))
        grey = cv2.resize(grey, (w * f, h * f), interpolation=cv2.INTER_LINEAR)
    return binarize(grey, cfg)


def _no_hand(cfg: PreprocessConfig, area: float = 0.0) -> tuple[np.ndarray, HandGeometry]:
    s = cfg.silhouette_size
    return np.zeros((s, s), np.uint8), HandGeometry(False, area)


def normalise(mask: np.ndarray, cfg: PreprocessConfig = _DEFAULT) -> tuple[np.ndarray, HandGeometry]:
    """Binary mask -> (240, 240) hand-centred silhouette in {0, 255} and what was found (steps 2-6
    of the module docstring). Contours, not pixel labelling: a few hundred points, not 10^5 pixels."""
    h, w = mask.shape
    contours, hier = cv2.findContours((mask > 127).astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return _no_hand(cfg)
    hier = hier[0]  # (N, 4): next, previous, first child, parent
    outer = [i for i in range(len(contours)) if hier[i][3] < 0]
    # polygon area through the boundary pixels' centres, plus the half pixel outside them
    areas = np.array([cv2.contourArea(contours[i]) + 0.5 * len(contours[i]) for i in outer])
    order = np.argsort(-areas, kind="stable")
    hand_i, hand_area = outer[int(order[0])], float(areas[order[0]])
    if hand_area < cfg.min_hand_area * h * w:
        return _no_hand(cfg, hand_area / (h * w))
    second = float(areas[order[1]] / hand_area) if len(outer) > 1 else 0.0

    # the hand alone, every hole filled, on its bounding box with a 1 px black border
    x, y, bw, bh = cv2.boundingRect(contours[hand_i])
    off = (1 - x, 1 - y)
    solid = np.zeros((bh + 2, bw + 2), np.uint8)
    cv2.drawContours(solid, contours, hand_i, 1, cv2.FILLED, offset=off)
    dist = cv2.distanceTransform(solid, cv2.DIST_L2, 5)  # the frame's border counts as background
    r = max(float(dist.max()), 1.0)  # refined below once the arm's side is known
    hand = solid
    child = hier[hand_i][2]
    while child >= 0:  # keep the holes of at least `hole_fill` r^2 (the Ok ring), fill the rest
        if cv2.contourArea(contours[child]) >= cfg.hole_fill * r * r:
            if hand is solid:
                hand = solid.copy()
            cv2.drawContours(hand, contours, child, 0, cv2.FILLED, offset=off)
            cv2.drawContours(hand, contours, child, 1, 1, offset=off)  # the hole's rim is hand
        child = hier[child][0]

    # where the arm enters: the frame edge touched longest (more than a fingertip's worth)
    # (within `edge_tolerance` of the side: masks often lose a pixel or two at the border)
    tol = max(1, round(cfg.edge_tolerance * max(h, w)))
    inner = solid[1:-1, 1:-1]
    lines = (inner[-1], inner[:, 0], inner[0], inner[:, -1])
    near_edge = (y + bh > h - tol, x < tol, y < tol, x + bw > w - tol)
    contact = [int(line.sum()) if near else 0 for line, near in zip(lines, near_edge)]
    touched = sum(c > 0.25 * r for c in contact)
    contact[0] *= cfg.bottom_prior  # cameras mostly see the arm come from below
    k = int(np.argmax(contact)) if max(contact) > 0.5 * r else None
    if k is not None:  # the arm leaves through edge k: turn that edge to the bottom (exactly), aim
        if k:          # at the middle of its contact
            hand, solid = np.ascontiguousarray(np.rot90(hand, k)), np.ascontiguousarray(np.rot90(solid, k))
        anchor, edge = (float(np.flatnonzero(solid[-2]).mean()), float(solid.shape[0])), EDGES[k]
    else:  # no edge: an arm that ends mid-frame (a sleeve, a hand held up), or a hand cut at the wrist
        anchor, edge = _forearm(solid, r), "sleeve"
    arm = anchor is not None
    if arm:  # then turn it about its centroid until the arm points (nearly) straight down
        mom = cv2.moments(solid, binaryImage=True)
        centre = (mom["m10"] / mom["m00"], mom["m01"] / mom["m00"])
        hand, dist = _arm_down(hand, solid, centre, anchor, cfg.arm_tilt_keep)
    else:
        edge = None
    hh, ww = hand.shape
    # The palm: the largest disc within `palm_reach` largest-disc radii of the hand's far end
    # (fingertips). A forearm that widens towards the camera can hold a bigger disc than the
    # palm, but only farther from the fingers.
    top = int(np.argmax(hand.any(axis=1))) if arm else 0
    near = dist[: top + int(cfg.palm_reach * r) + 1] if arm else dist
    cy, cx = np.unravel_index(int(np.argmax(near)), near.shape)
    r = max(float(dist[cy, cx]), 1.0)
    bottom = int(np.flatnonzero(hand.any(axis=1))[-1]) if arm else hh - 1
    gap = (bottom - cy) / r if arm else 0.0

    if arm:  # cut the forearm across, perpendicular to the arm
        hand[min(hh, cy + int(round(cfg.forearm_keep * r)) + 1) :] = 0
    bx, by, cw, ch = cv2.boundingRect(hand)
    if cw == 0 or ch == 0:
        return _no_hand(cfg, hand_area / (h * w))
    crop = hand[by : by + ch, bx : bx + cw]

    # pad to a square: the arm's cut on the bottom edge, `margin` of the side elsewhere
    side = int(np.ceil(max(ch, cw) * (1.0 + 2.0 * cfg.margin)))
    top = side - ch if arm else (side - ch) // 2
    left = (side - cw) // 2
    square = cv2.copyMakeBorder(crop, top, side - ch - top, left, side - cw - left, cv2.BORDER_CONSTANT, value=0)
    s = cfg.silhouette_size
    out = cv2.resize(square * np.uint8(255), (s, s), interpolation=cv2.INTER_AREA if side > s else cv2.INTER_LINEAR)
    _, out = cv2.threshold(out, 127, 255, cv2.THRESH_BINARY)
    return out, HandGeometry(True, hand_area / (h * w), second, edge, touched, gap, r)


def _forearm(solid: np.ndarray, r: float) -> tuple[float, float] | None:
    """Where the arm is, for a hand that touches no frame edge: the blunt end of its long axis.

    The arm ended mid-frame (a sleeve, a hand held up in front of the body) or was cut at the
    wrist: either way that end is cut straight across, as wide as a forearm, while the other end
    tapers into fingers or rounds into a fist. Each end's width is its area within 0.6 largest-disc
    radii of the end, along the axis; the wider one is the arm when it is clearly wider (by 40 %),
    else the lower one is (cameras mostly see the arm from below). None for a compact blob
    (elongation under 1.5) or one with no end as wide as a largest-disc radius: no arm to turn by."""
    ys, xs = np.nonzero(solid)
    pts = np.stack([xs, ys], 1).astype(np.float64)
    mean = pts.mean(0)
    evals, evecs = np.linalg.eigh(np.cov((pts - mean).T))
    if evals[0] <= 0 or evals[1] / evals[0] < 1.5 ** 2:
        return None
    u = evecs[:, 1]
    t = (pts - mean) @ u
    depth = max(1.0, 0.6 * r)
    lo, hi = float(t.min()), float(t.max())
    widths = [float((t <= lo + depth).sum()) / depth, float((t >= hi - depth).sum()) / depth]
    if max(widths) < r:
        return None
    ends = [mean + lo * u, mean + hi * u]
    if abs(widths[0] - widths[1]) <= 0.4 * max(widths):
        k = int(ends[1][1] > ends[0][1])  # close: the lower end
    else:
        k = int(widths[1] > widths[0])
    return float(ends[k][0]), float(ends[k][1])


def _arm_down(hand: np.ndarray, solid: np.ndarray, centre: tuple[float, float],
              anchor: tuple[float, float], keep_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """`hand` (holes kept) turned about `centre` until the arm (towards `anchor`) is at most
    `keep_deg` from straight down, on a canvas that holds all of it; and the distance transform of
    the turned solid hand. A tilt within `keep_deg` is left as it is, so the pipeline stays
    idempotent and a hand's own slight tilt is the model's to read."""
    dx, dy = anchor[0] - centre[0], anchor[1] - centre[1]
    tilt = float(np.degrees(np.arctan2(dx, dy)))  # 0 when the arm already points down
    angle = float(np.sign(tilt)) * max(0.0, abs(tilt) - keep_deg)
    h, w = hand.shape
    if abs(angle) < 0.5:
        return hand, cv2.distanceTransform(solid, cv2.DIST_L2, 5)
    side = int(np.ceil(np.hypot(h, w))) + 2
    M = cv2.getRotationMatrix2D(centre, -angle, 1.0)
    M[:, 2] += (side / 2 - centre[0], side / 2 - centre[1])
    both = cv2.warpAffine(np.dstack([hand, solid]) * np.uint8(255), M, (side, side), flags=cv2.INTER_LINEAR)
    hand_r = (both[:, :, 0] > 127).astype(np.uint8)
    solid_r = (both[:, :, 1] > 127).astype(np.uint8)
    return hand_r, cv2.distanceTransform(solid_r, cv2.DIST_L2, 5)


def analyse(frame: np.ndarray, cfg: PreprocessConfig = _DEFAULT) -> tuple[np.ndarray, HandGeometry]:
    """Any frame -> ((240, 240) silhouette, HandGeometry)."""
    return normalise(binarize_frame(frame, cfg), cfg)


def silhouette(frame: np.ndarray, cfg: PreprocessConfig = _DEFAULT) -> np.ndarray:
    """Any frame -> (240, 240) uint8 hand-centred silhouette in {0, 255} (white hand on black)."""
    return analyse(frame, cfg)[0]


def to_input(sil: np.ndarray, size: int) -> np.ndarray:
    """(240, 240) uint8 silhouette -> (size, size) float32 in [0, 1] (area-averaged)."""
    if sil.shape[0] != size or sil.shape[1] != size:
        sil = cv2.resize(sil, (size, size), interpolation=cv2.INTER_AREA)
    return sil.astype(np.float32) * (1.0 / 255.0)


def preprocess_with_geometry(frame: np.ndarray, size: int,
                             cfg: PreprocessConfig = _DEFAULT) -> tuple[np.ndarray, HandGeometry]:
    """Any frame -> (model input (size, size) float32 in [0, 1], HandGeometry). The classifier
    calls this, every training sample goes through it (`preprocess`)."""
    sil, geom = analyse(frame, cfg)
    return to_input(sil, size), geom


def preprocess(frame: np.ndarray, size: int, cfg: PreprocessConfig = _DEFAULT) -> np.ndarray:
    """Any frame -> model input (size, size) float32 in [0, 1]: `to_input(silhouette(frame))`."""
    return preprocess_with_geometry(frame, size, cfg)[0]


class BackgroundSubtractor:
    """Silhouettes from a camera in front of any background: capture the empty scene first.

    `learn(frame)` averages empty-scene frames; `__call__(frame)` returns the 240 px silhouette of
    whatever differs from that background by more than `cfg.bg_diff_threshold` grey levels.
    """

    def __init__(self, cfg: PreprocessConfig = _DEFAULT) -> None:
        self.cfg = cfg
        self._bg: np.ndarray | None = None
        self._n = 0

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
