"""Synthetic hand silhouettes: the six gestures, `None`, and the transitions between them.

A hand is drawn from a few primitives in *hand units* (1 unit = the palm's width) with y up and the
origin at the wrist: a rounded palm, fingers as capsules whose projected length shrinks as they
curl towards the camera, a thumb, the Ok ring, and a separate side view for C. A `Pose` places it
in the 240 px frame (wrist position, size, tilt, arm bend). The forearm always runs out of the
frame, as in the dataset.

Transitions (`HandRenderer`): the hand enters from and leaves through the frame's edge; between two
gestures the two shapes are morphed through their signed distance fields while the pose drifts.
Every rendered frame comes with a soft target (class probabilities): mid-morph frames are a blend
of the two gestures, a hand half out of the frame is a blend with None. Training on those targets
teaches the classifier to be unsure exactly where the temporal filter must not fire.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from hsi import GESTURES
from hsi.vision.shapes import morph, ragged
from hsi.vision.config import RenderConfig

HAND_GESTURES = GESTURES[:-1]  # the six with a hand
_DEFAULT = RenderConfig()


@dataclass(frozen=True)
class Anatomy:
    """The person: proportions relative to a typical hand (1 = the dataset's author, roughly)."""

    finger_length: float = 1.0  # factor on every finger's and the thumb's length
    finger_width: float = 1.0  # factor on every finger's and the thumb's width
    spread_deg: float = 0.0  # extra fan (degrees) between extended fingers, index and pinky most
    thumb_deg: float = 0.0  # extra outward angle (degrees) of an extended thumb
    wrist_width: float = 1.0  # factor on the forearm's width


@dataclass(frozen=True)
class AnatomyRange:
    """A box of anatomies, sampled uniformly: (low, high) per `Anatomy` field."""

    finger_length: tuple[float, float]
    finger_width: tuple[float, float]
    spread_deg: tuple[float, float]
    thumb_deg: tuple[float, float]
    wrist_width: tuple[float, float]

    def sample(self, rng: np.random.Generator) -> Anatomy:
        return Anatomy(**{f: float(rng.uniform(*getattr(self, f))) for f in Anatomy.__dataclass_fields__})


# Training draws from TRAIN_ANATOMY; UNSEEN_ANATOMY (long, thin, widely spread fingers, the thumb
# far out, a broad wrist) lies outside it in every parameter and is only ever evaluated on.
TRAIN_ANATOMY = AnatomyRange(finger_length=(0.8, 1.12), finger_width=(0.82, 1.25), spread_deg=(0.0, 12.0),
                             thumb_deg=(0.0, 22.0), wrist_width=(0.75, 1.25))
UNSEEN_ANATOMY = AnatomyRange(finger_length=(1.16, 1.3), finger_width=(0.66, 0.78), spread_deg=(14.0, 22.0),
                              thumb_deg=(26.0, 40.0), wrist_width=(1.3, 1.45))


@dataclass(frozen=True)
class Pose:
    """Where and how the hand sits in the frame."""

    x: float = 0.5  # wrist x, fraction of the frame width
    y: float = 0.75  # wrist y, fraction of the frame height (down)
    scale: float = 1.0  # hand size; 1 = palm width of 0.2 frame
    tilt_deg: float = 0.0  # hand rotation, positive = counter-clockwise
    arm_deg: float = 0.0  # extra bend of the forearm relative to the hand
    spread: float = 1.0  # finger spread factor
    mirror: bool = False  # left hand
    anatomy: Anatomy = Anatomy()

    @staticmethod
    def random(rng: np.random.Generator, cfg: RenderConfig = _DEFAULT, anatomy: Anatomy | None = None) -> Pose:
        return Pose(
            x=float(rng.uniform(0.3, 0.7)),
            y=float(rng.uniform(0.62, 0.85)),
            scale=float(rng.uniform(*cfg.scale)),
            tilt_deg=float(rng.uniform(-cfg.rotate_deg, cfg.rotate_deg)),
            arm_deg=float(rng.uniform(-20, 20)),
            spread=float(rng.uniform(0.6, 1.4)),
            mirror=bool(rng.random() < 0.5),
            anatomy=anatomy or Anatomy(),
        )


def _lerp_pose(a: Pose, b: Pose, t: float) -> Pose:
    f = lambda u, v: u + (v - u) * t  # noqa: E731
    return replace(a, x=f(a.x, b.x), y=f(a.y, b.y), scale=f(a.scale, b.scale), tilt_deg=f(a.tilt_deg, b.tilt_deg),
                   arm_deg=f(a.arm_deg, b.arm_deg), spread=f(a.spread, b.spread))


# Fingers: (base x, base y, length, width) in hand units, index..pinky; the thumb separately.
_FINGERS = [(-0.34, 0.95, 0.95, 0.22), (-0.11, 1.0, 1.05, 0.23), (0.12, 0.97, 0.97, 0.22), (0.35, 0.88, 0.75, 0.2)]
_THUMB = (-0.42, 0.3, 0.8, 0.27)

# Per gesture: curl of index..pinky (0 extended, 1 curled), finger fan angles (deg, + = to the
# left), thumb (angle deg from up, + = outwards, curl).
_SPECS: dict[str, dict] = {
    "Palm": dict(curl=(0, 0, 0, 0), fan=(4, 1, -2, -5), thumb=(25, 0.0)),
    "Fist": dict(curl=(1, 1, 1, 1), fan=(0, 0, 0, 0), thumb=(-40, 0.8)),
    "L": dict(curl=(0, 1, 1, 1), fan=(2, 0, 0, 0), thumb=(85, 0.0)),
    "Peace": dict(curl=(0, 0, 1, 1), fan=(12, -10, 0, 0), thumb=(-40, 0.8)),
    "Ok": dict(curl=(1, 0, 0, 0), fan=(0, 6, -4, -14), thumb=(0, 0.0), ring=True),
}


class _Canvas:
    """Draws in hand units onto a padded square canvas; `to_px` maps local -> canvas px."""

    def __init__(self, size: int, pose: Pose, pad: int) -> None:
        self.img = np.zeros((size + 2 * pad, size + 2 * pad), np.uint8)
        self.unit = 0.2 * size * pose.scale
        self.origin = np.array([pad + pose.x * size, pad + pose.y * size])
        a = math.radians(pose.tilt_deg)
        sx = -1.0 if pose.mirror else 1.0
        # local (x right, y up) -> image (x right, y down), rotated by tilt, mirrored
        self.m = np.array([[math.cos(a) * sx, math.sin(a)], [-math.sin(a) * sx, math.cos(a)]]) * self.unit
        self.m[:, 1] *= -1

    def to_px(self, pts) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(pts, np.float64))
        return pts @ self.m.T + self.origin

    def poly(self, pts) -> None:
        p = np.round(self.to_px(pts) * 16).astype(np.int32)
        cv2.fillPoly(self.img, [p], 255, cv2.LINE_AA, shift=4)

    def capsule(self, p0, p1, width: float) -> None:
        a, b = self.to_px([p0, p1])
        t = max(1, int(round(width * self.unit)))
        cv2.line(self.img, tuple(np.round(a).astype(int)), tuple(np.round(b).astype(int)), 255, t, cv2.LINE_AA)
        for c in (a, b):  # round caps
            cv2.circle(self.img, tuple(np.round(c).astype(int)), t // 2, 255, -1, cv2.LINE_AA)

    def polyline(self, pts, width: float) -> None:
        for p0, p1 in zip(pts[:-1], pts[1:]):
            self.capsule(p0, p1, width)

    def ring(self, centre, radius: float, width: float) -> None:
        c = self.to_px([centre])[0]
        cv2.circle(self.img, tuple(np.round(c).astype(int)), int(round(radius * self.unit)), 255,
                   max(1, int(round(width * self.unit))), cv2.LINE_AA)


def _arm(cv: _Canvas, pose: Pose) -> None:
    """Forearm from the wrist out past the frame edge (long enough for any pose)."""
    a = math.radians(pose.arm_deg)
    d = np.array([math.sin(a), -math.cos(a)])  # local direction, pointing away from the fingers
    n = np.array([d[1], -d[0]]) * pose.anatomy.wrist_width
    far = d * 12.0
    cv.poly([n * 0.42 + [0, 0.15], far + n * 0.6, far - n * 0.6, -n * 0.42 + [0, 0.15]])


def _palm(cv: _Canvas) -> None:
    cv.poly([(-0.45, 0.0), (0.45, 0.0), (0.5, 0.55), (0.46, 0.9), (0.2, 1.0), (-0.2, 1.02), (-0.48, 0.92),
             (-0.52, 0.5)])


def _draw_hand(cv: _Canvas, gesture: str, pose: Pose, rng: np.random.Generator | None) -> None:
    spec = _SPECS[gesture]
    an = pose.anatomy
    _palm(cv)
    jit = (lambda s: float(rng.normal(0, s))) if rng is not None else (lambda s: 0.0)
    fan_out = (1.5, 0.5, -0.5, -1.5)  # index..pinky: how far each leans out when the hand spreads
    for (bx, by, length, width), curl, fan, out in zip(_FINGERS, spec["curl"], spec["fan"], fan_out):
        curl = min(1.0, max(0.0, curl + abs(jit(0.08)) * (1 if curl < 0.5 else -1)))
        proj = length * an.finger_length * (1.0 - 0.82 * curl)  # curled towards the camera: a knuckle stub
        extra = an.spread_deg * out / 1.5 if curl < 0.5 else 0.0
        ang = math.radians(fan * pose.spread + extra + jit(3))
        tip = (bx - math.sin(ang) * proj, by + math.cos(ang) * proj)
        cv.capsule((bx, by - 0.1), tip, width * an.finger_width)
    t_ang, t_curl = spec["thumb"]
    bx, by, length, width = _THUMB
    length, width = length * an.finger_length, width * an.finger_width
    if spec.get("ring"):
        # Ok: thumb and index touch in a ring on the index side of the hand.
        cv.ring((-0.5, 1.08 + jit(0.03)), 0.3 * (1 + jit(0.05)), 0.17 * an.finger_width)
        cv.capsule((bx, by), (-0.75, 0.85), width)
        cv.capsule((-0.34, 0.85), (-0.35, 1.2), 0.2 * an.finger_width)
        return
    if t_curl < 0.5:
        t_ang += an.thumb_deg
    ang = math.radians(t_ang + jit(4))
    proj = length * (1.0 - 0.7 * t_curl)
    mid = (bx - math.sin(ang) * proj * 0.5, by + math.cos(ang) * proj * 0.5)
    tip = (bx - math.sin(ang) * proj, by + math.cos(ang) * proj + 0.08 * (1 if t_ang > 45 else 0))
    cv.polyline([(bx + 0.1, by - 0.2), mid, tip], width)


def _draw_c(cv: _Canvas, pose: Pose, rng: np.random.Generator | None) -> None:
    """C seen from the side: the hand's edge rises from the wrist, fingers curl over the top to
    the index side, the thumb curls under, with a gap between the tips."""
    o = 1.0 + (float(rng.normal(0, 0.12)) if rng is not None else 0.0)  # openness
    cv.poly([(-0.1, 0.0), (0.45, 0.0), (0.6, 0.6), (0.55, 1.1), (0.3, 1.45), (-0.1, 1.5), (-0.2, 0.9)])
    top = [(0.2, 1.3), (-0.35, 1.45), (-0.85, 1.35), (-1.15, 1.15 + 0.05 * o), (-1.25, 0.95 + 0.1 * o)]
    w = pose.anatomy.finger_width
    cv.polyline(top, 0.44 * w)
    thumb = [(0.0, 0.35), (-0.45, 0.2), (-0.85, 0.25), (-1.05, 0.38 - 0.08 * o)]
    cv.polyline(thumb, 0.28 * w)


def render_pose(gesture: str, pose: Pose, rng: np.random.Generator | None = None,
                cfg: RenderConfig = _DEFAULT, *, with_visibility: bool = False):
    """Draw one gesture (or "None": an empty frame) at `pose`. Returns the (size, size) uint8
    silhouette, or (silhouette, visible fraction of the hand) with `with_visibility`."""
    if gesture not in GESTURES:
        raise ValueError(f"unknown gesture {gesture!r}; expected one of {GESTURES}")
    size = cfg.size * cfg.supersample
    pad = size // 2
    if gesture == "None":
        img = np.zeros((cfg.size, cfg.size), np.uint8)
        return (img, 0.0) if with_visibility else img
    hand = _Canvas(size, pose, pad)
    if gesture == "C":
        _draw_c(hand, pose, rng)
    else:
        _draw_hand(hand, gesture, pose, rng)
    total = int(np.count_nonzero(hand.img > 127))
    visible = int(np.count_nonzero(hand.img[pad:-pad, pad:-pad] > 127))
    _arm(hand, pose)
    img = hand.img[pad:-pad, pad:-pad]
    if cfg.supersample > 1:
        img = cv2.resize(img, (cfg.size, cfg.size), interpolation=cv2.INTER_AREA)
    img = np.where(img > 127, 255, 0).astype(np.uint8)
    if with_visibility:
        return img, visible / max(total, 1)
    return img


def one_hot(label: str) -> np.ndarray:
    t = np.zeros(len(GESTURES), np.float32)
    t[GESTURES.index(label)] = 1.0
    return t


def _visibility_target(gesture: str, visible: float) -> np.ndarray:
    """A hand that is mostly out of the frame is None; mostly in, the gesture; a blend between."""
    w = float(np.clip((visible - 0.35) / 0.45, 0.0, 1.0))
    return w * one_hot(gesture) + (1.0 - w) * one_hot("None")


def _finish(img: np.ndarray, rng: np.random.Generator, cfg: RenderConfig) -> np.ndarray:
    if rng.random() < cfg.edge_noise:
        img = ragged(img, rng, amplitude_px=float(rng.uniform(0.5, 2.5)), holes=2, specks=2)
    return img


def render(gesture: str, rng: np.random.Generator, cfg: RenderConfig = _DEFAULT) -> np.ndarray:
    """One random, fully visible rendering of `gesture` (random pose, scale, position, edges)."""
    return _finish(render_pose(gesture, Pose.random(rng, cfg), rng, cfg), rng, cfg)


def render_frame(gesture: str, rng: np.random.Generator, *, anatomy: Anatomy | None = None,
                 shape: tuple[int, int] = (240, 320), edge_p: tuple[float, float, float, float] = (0.65, 0.15, 0.05, 0.15),
                 scale: tuple[float, float] = (0.55, 2.0)) -> np.ndarray:
    """A camera-like (H, W) frame of `gesture`: the arm enters from an edge (bottom, left, top,
    right with probabilities `edge_p`), the hand at a random size (`scale`: 1 = palm width a
    fifth of the shorter side, 2 = the hand fills the frame) and place."""
    h, w = shape
    side = min(h, w)
    k = int(rng.choice(4, p=np.asarray(edge_p) / sum(edge_p)))
    cfg = RenderConfig(size=side, supersample=1)
    sc = float(rng.uniform(*scale))
    pose = replace(Pose.random(rng, cfg, anatomy), scale=sc,
                   y=float(rng.uniform(min(0.93, max(0.6, 0.42 * sc + 0.05)), 0.95)))
    sq = np.ascontiguousarray(np.rot90(render_pose(gesture, pose, rng, cfg), -k))  # arm towards EDGES[k]
    out = np.zeros(shape, np.uint8)
    if h == w:
        return sq
    if w > h:  # the square sits at the arm's side, anywhere along a bottom or top arm
        x0 = {1: 0, 3: w - side}.get(k, int(rng.integers(0, w - side + 1)))
        out[:, x0 : x0 + side] = sq
    else:
        y0 = {0: h - side, 2: 0}.get(k, int(rng.integers(0, h - side + 1)))
        out[y0 : y0 + side] = sq
    return out


def _off_frame(pose: Pose, rng: np.random.Generator) -> Pose:
    """Where a hand goes when it leaves: down through the bottom edge, or out at a side."""
    side = rng.random()
    if side < 0.6:
        return replace(pose, y=1.15 + 0.3 * pose.scale)
    return replace(pose, x=-0.35 if side < 0.8 else 1.35, y=pose.y + 0.1)


def random_training_sample(rng: np.random.Generator, cfg: RenderConfig = _DEFAULT,
                           anatomy: Anatomy | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A rendered training silhouette and its soft target: 50% a clean gesture, 25% a frame of a
    morph between two gestures, 25% a hand partly out of the frame (entering, leaving, partial)."""
    kind = rng.random()
    g = HAND_GESTURES[int(rng.integers(len(HAND_GESTURES)))]
    pose = Pose.random(rng, cfg, anatomy)
    if kind < 0.5:
        return _finish(render_pose(g, pose, rng, cfg), rng, cfg), one_hot(g)
    if kind < 0.75:
        h = HAND_GESTURES[int(rng.integers(len(HAND_GESTURES)))]
        t = float(rng.uniform(0.0, 1.0))
        seed = int(rng.integers(2**31))
        a = render_pose(g, pose, np.random.default_rng(seed), cfg)
        b = render_pose(h, replace(pose, tilt_deg=pose.tilt_deg + float(rng.normal(0, 5))),
                        np.random.default_rng(seed + 1), cfg)
        return _finish(morph(a, b, t), rng, cfg), (1 - t) * one_hot(g) + t * one_hot(h)
    t = float(rng.uniform(0.0, 1.0))
    img, vis = render_pose(g, _lerp_pose(pose, _off_frame(pose, rng), t), rng, cfg, with_visibility=True)
    return _finish(img, rng, cfg), _visibility_target(g, vis)


class HandRenderer:
    """A scripted hand in front of the camera: `frame(shown, t)` renders what it shows at `t` (s).

    When `shown` changes the hand moves: from "None" it enters through the frame's edge, to
    "None" it leaves, between two gestures it morphs over `transition_s` while its pose drifts.
    Deterministic for a given seed and call sequence.
    """

    def __init__(self, seed: int = 0, cfg: RenderConfig = _DEFAULT, *,
                 transition_s: tuple[float, float] = (0.1, 0.25), edge_noise: bool = True) -> None:
        self.rng = np.random.default_rng(seed)
        self.cfg = cfg
        self.transition_s = transition_s
        self.edge_noise = edge_noise
        self._shown = "None"
        self._prev = "None"
        self._t_change = -1e9
        self._dur = 0.2
        self._pose = Pose.random(self.rng, cfg)
        self._pose_from = self._pose
        self._shape_seed = int(self.rng.integers(2**31))
        self._prev_seed = self._shape_seed
        self._off = _off_frame(self._pose, self.rng)

    def frame(self, shown: str, t: float) -> np.ndarray:
        """(size, size) uint8 silhouette of the hand at time `t` (s)."""
        if shown not in GESTURES:
            raise ValueError(f"unknown gesture {shown!r}; expected one of {GESTURES}")
        if shown != self._shown:
            self._prev, self._shown, self._t_change = self._shown, shown, t
            self._dur = float(self.rng.uniform(*self.transition_s))
            self._prev_seed, self._shape_seed = self._shape_seed, int(self.rng.integers(2**31))
            self._pose_from = self._pose
            if self._prev == "None":  # a new entry: new pose, new way in
                self._pose = self._pose_from = Pose.random(self.rng, self.cfg)
                self._off = _off_frame(self._pose, self.rng)
            elif shown != "None":  # a gesture change moves the hand a little
                self._pose = replace(self._pose, x=float(np.clip(self._pose.x + self.rng.normal(0, 0.04), 0.3, 0.7)),
                                     tilt_deg=self._pose.tilt_deg + float(self.rng.normal(0, 5)))
        u = float(np.clip((t - self._t_change) / self._dur, 0.0, 1.0))
        # a slow sway while the hand holds still (people do not hold still)
        sway = replace(self._pose, x=self._pose.x + 0.01 * math.sin(2.1 * t), tilt_deg=self._pose.tilt_deg + 2 * math.sin(1.3 * t))
        cfg = self.cfg
        if self._shown == "None" and self._prev == "None":
            img = np.zeros((cfg.size, cfg.size), np.uint8)
        elif self._prev == "None":  # entering
            img = render_pose(self._shown, _lerp_pose(self._off, sway, u), np.random.default_rng(self._shape_seed), cfg)
        elif self._shown == "None":  # leaving
            img = render_pose(self._prev, _lerp_pose(sway, self._off, u), np.random.default_rng(self._prev_seed), cfg)
        elif u >= 1.0:
            img = render_pose(self._shown, sway, np.random.default_rng(self._shape_seed), cfg)
        else:
            pose = _lerp_pose(self._pose_from, sway, u)
            a = render_pose(self._prev, pose, np.random.default_rng(self._prev_seed), cfg)
            b = render_pose(self._shown, pose, np.random.default_rng(self._shape_seed), cfg)
            img = morph(a, b, u)
        if self.edge_noise and img.any():
            img = ragged(img, self.rng, amplitude_px=1.0, holes=1, specks=1)
        return img
