"""What one robot's forward camera sees of the operator's hand: the sight line, then the frame.

Onboard perception: every robot reads the operator's gesture from its own camera (`ViewConfig`,
by default the Raspberry Pi camera v2 of a TurtleBot3 Burger at 160 x 120 px). This module is
the pure model of that view; a node feeds the frames to the classifier. Units: metres, radians,
pixels. The world is the plane: a pose is ``(x, y, theta)``, ``theta`` the heading (0 = +x,
counter-clockwise positive), and the camera sits at the robot's centre, looking along it.

Geometry (`sight` for one robot, `sights` for N at once, the same formulae). With ``d = hand -
camera`` and ``phi`` the hand's facing (the palm's normal, rad):

| quantity   | formula                           | meaning |
|------------|-----------------------------------|---------|
| `distance` | ``|d|``                           | m |
| `bearing`  | ``wrap(atan2(d_y, d_x) - theta)`` | rad, the hand's direction in the camera frame, positive = left |
| `aspect`   | ``-(cos phi, sin phi) . d / |d|``  | cosine of the facing's angle to the hand -> camera direction |

(`aspect` 1: palm-on; 0: edge-on; negative: the camera sees the back of the hand.) The first
rule that holds names the `reason` the hand is not seen:

| reason       | when |
|--------------|------|
| `"range"`    | ``distance > range_m`` or ``distance < min_range_m`` |
| `"fov"`      | ``|bearing| > fov / 2`` |
| `"occluded"` | ``0 < (c - camera) . d < |d|^2`` and ``|(c - camera) x d| < r |d|`` for another robot's centre ``c`` |

with ``r = occluder_radius_m``: a robot whose centre lies strictly between camera and hand along
the sight line, and whose disc crosses that line, blocks it; one behind the hand or behind the
camera blocks nothing.

Image (`project`). The canonical frame (the operator's hand as a silhouette: white hand on black,
the forearm running out of the bottom edge, as `hsi.vision.render.HandRenderer.frame` and the dataset
make it; any size, its height showing ``hand_size_m``) is placed in the robot's frame by a
pinhole camera of focal length ``f = (width / 2) / tan(fov / 2)`` px:

1. scaled so that its height spans ``f * hand_size_m / distance`` px (its width likewise, times
   the foreshortening ``max(|aspect|, min_aspect)``), mirrored left-right when ``aspect < 0``;
2. its centre at ``u = width / 2 - f * tan(bearing)``, ``v = height / 2``;
3. the arm continued: the frame's bottom row is repeated down to the robot frame's bottom edge,
   so the forearm enters from the bottom edge, as a real arm does, however small the hand
   (`hsi.vision.preprocess` finds the arm where the hand touches a frame edge);
4. rolled about the image centre by ``rho ~ N(0, roll_deg)`` degrees;
5. blurred, Gaussian sigma ``blur_px_per_m * distance`` px, and left grey: the classifier's own
   pipeline thresholds (Otsu's level, floored at `PreprocessConfig.min_threshold`);
6. salt and pepper: ``Binomial(width * height, noise)`` pixels drawn with replacement, each set
   to 0 or 255 with probability 1/2.

A hand not seen gives a black frame with the same noise. Shrinking goes through area-average
resizes first (exact halvings, then the rest: a bilinear warp that shrinks by more than 2 skips
pixels, and thin fingers would flicker from frame to frame), then one ``cv2.warpAffine`` does the
residual scale, the mirror, the shift and the roll. About 0.1 ms a frame (0.2 ms with the blur
of 5 m) on one core of the development machine. Every frame draws the roll, then the noise, from
the ``rng`` given: the same rng state gives the same frame, visible or not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from hsi.vision.config import ViewConfig

_DEFAULT = ViewConfig()
_ROWS = 512  # cameras per block in `sights`: (block, N) temporaries, a few MB at N = 1000


@dataclass(frozen=True)
class Sight:
    """One camera's line of sight to the hand (see the module docstring for the formulae).

    `visible` False: `reason` says why ("range", "fov" or "occluded"); "" when visible. The
    other fields are filled either way: `distance` m, `bearing` rad (positive = left of the
    heading), `aspect` in [-1, 1] (1 palm-on, 0 edge-on, negative: the back of the hand)."""

    visible: bool
    reason: str
    distance: float
    bearing: float
    aspect: float


def focal_px(cfg: ViewConfig = _DEFAULT) -> float:
    """The pinhole's focal length in px: ``(width / 2) / tan(fov / 2)`` (132.6 px by default)."""
    return (cfg.width / 2) / math.tan(math.radians(cfg.fov_deg) / 2)


def hand_px(distance: float, cfg: ViewConfig = _DEFAULT) -> float:
    """Height (px) the canonical frame spans in the robot's frame at `distance` (m):
    ``f * hand_size_m / distance`` (33 px at 1 m by default). The classifier's per-frame accuracy
    falls with it (`scripts/bench_view.py`): a caller may skip frames where it is small."""
    return focal_px(cfg) * cfg.hand_size_m / distance


def _lines(hand_xy, hand_facing: float, x: np.ndarray, y: np.ndarray, theta: np.ndarray):
    """(d_x, d_y, distance, bearing, aspect) of cameras at (x, y, theta): arrays of one shape."""
    dx, dy = hand_xy[0] - x, hand_xy[1] - y
    distance = np.hypot(dx, dy)
    a = np.arctan2(dy, dx) - theta
    bearing = np.arctan2(np.sin(a), np.cos(a))
    toward = -(math.cos(hand_facing) * dx + math.sin(hand_facing) * dy)
    aspect = np.divide(toward, distance, out=np.zeros_like(distance), where=distance > 0)
    return dx, dy, distance, bearing, aspect


def _blocked(rx: np.ndarray, ry: np.ndarray, dx, dy, r: float, reach: float = math.inf) -> np.ndarray:
    """Whether an occluder at ``(rx, ry)`` from the camera lies on the sight line ``d`` strictly
    between camera and hand, within ``r``: ``0 < t < 1`` and ``|rel x d| < r |d|``, written
    without a division (``0 < rel . d < |d|^2``); and, in height, where its disc first meets the
    line (``t = (rel . d - sqrt(r^2 |d|^2 - (rel x d)^2)) / |d|^2``) before ``reach`` (the share
    of the line that runs below the occluder's top: `occluding_share`). Elementwise, any
    broadcastable shapes."""
    dd = dx * dx + dy * dy
    along = rx * dx + ry * dy
    cross = rx * dy - ry * dx
    hit = (along > 0) & (along < dd) & (cross * cross < r * r * dd)
    if reach < 1.0:
        near = along - np.sqrt(np.maximum(r * r * dd - cross * cross, 0.0))  # (t |d|^2 where the disc meets the line)
        hit &= near < reach * dd
    return hit


def occluding_share(cfg: ViewConfig) -> float:
    """The share of the sight line, from the camera, that runs lower than another robot's top:
    ``(occluder_height - camera_height) / (hand_height - camera_height)`` (1 without a
    ``hand_height_m``: the flat world, where any robot on the line hides the hand)."""
    if cfg.hand_height_m is None or cfg.hand_height_m <= cfg.occluder_height_m:
        return 1.0
    return max(0.0, (cfg.occluder_height_m - cfg.camera_height_m) / (cfg.hand_height_m - cfg.camera_height_m))


def _reasons(distance: np.ndarray, bearing: np.ndarray, cfg: ViewConfig) -> np.ndarray:
    """The reason (str array, "" = seen so far) from range and field of view alone."""
    reason = np.full(distance.shape, "", dtype="<U8")
    reason[np.abs(bearing) > math.radians(cfg.fov_deg) / 2] = "fov"
    reason[(distance > cfg.range_m) | (distance < cfg.min_range_m)] = "range"  # range first: it overrides
    return reason


def sight(hand_xy, hand_facing: float, pose, others_xy=(), cfg: ViewConfig = _DEFAULT) -> Sight:
    """One robot's sight of the hand at ``hand_xy`` (m) facing ``hand_facing`` (rad, the palm's
    normal), from ``pose`` ``(x, y, theta)``; ``others_xy`` the (M, 2) centres (m) of the other
    robots, the possible occluders (may be empty)."""
    x, y, theta = (np.asarray([float(v)]) for v in pose)
    dx, dy, distance, bearing, aspect = _lines(hand_xy, hand_facing, x, y, theta)
    reason = str(_reasons(distance, bearing, cfg)[0])
    others = np.asarray(others_xy, dtype=np.float64).reshape(-1, 2)
    if not reason and _blocked(others[:, 0] - x, others[:, 1] - y, dx, dy, cfg.occluder_radius_m, occluding_share(cfg)).any():
        reason = "occluded"
    return Sight(not reason, reason, float(distance[0]), float(bearing[0]), float(aspect[0]))


def sights(hand_xy, hand_facing: float, poses, cfg: ViewConfig = _DEFAULT) -> list[Sight]:
    """`sight` for each of N robots at ``poses`` (N, 3), each one's occluders being all the
    others. Numpy throughout: only the robots that pass range and field of view are tested
    against the others, in blocks of (512, N) pairs (N = 100: about 0.2 ms)."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    x, y, theta = p[:, 0], p[:, 1], p[:, 2]
    dx, dy, distance, bearing, aspect = _lines(hand_xy, hand_facing, x, y, theta)
    reason = _reasons(distance, bearing, cfg)
    reach = occluding_share(cfg)
    todo = np.flatnonzero(reason == "")
    for start in range(0, todo.size, _ROWS):
        i = todo[start : start + _ROWS, None]  # (B, 1) cameras
        hit = _blocked(x[None, :] - x[i], y[None, :] - y[i], dx[i], dy[i], cfg.occluder_radius_m, reach)  # (B, N)
        hit[np.arange(i.shape[0]), i[:, 0]] = False  # a robot does not occlude itself
        reason[i[hit.any(axis=1), 0]] = "occluded"
    return [Sight(not r, str(r), d, b, a)
            for r, d, b, a in zip(reason.tolist(), distance.tolist(), bearing.tolist(), aspect.tolist())]


def project(frame: np.ndarray, sight: Sight, rng: np.random.Generator, cfg: ViewConfig = _DEFAULT) -> np.ndarray:
    """The robot's (height, width) uint8 camera frame of the canonical hand `frame` ((H, W)
    uint8, white hand on black, its height showing ``hand_size_m``) along `sight`: steps 1-6
    of the module docstring. Grey, not binary. Draws the roll, then the noise, from `rng`."""
    if frame.ndim != 2 or frame.dtype != np.uint8 or frame.size == 0:
        raise ValueError(f"project: expected a non-empty (H, W) uint8 frame, got {frame.dtype} {frame.shape}")
    roll = math.radians(cfg.roll_deg * float(rng.standard_normal()))
    out = np.zeros((cfg.height, cfg.width), np.uint8)
    if sight.visible:
        _place(frame, sight, roll, cfg, out)
    n = out.size
    k = int(rng.binomial(n, cfg.noise)) if cfg.noise > 0 else 0
    if k:
        out.reshape(-1)[rng.integers(0, n, k)] = rng.integers(0, 2, k, dtype=np.uint8) * np.uint8(255)
    return out


def _place(frame: np.ndarray, sight: Sight, roll: float, cfg: ViewConfig, out: np.ndarray) -> None:
    """Steps 1-5: scale, squash, mirror, continue the arm, shift, roll and blur into `out`."""
    f = focal_px(cfg)
    h, w = frame.shape
    ky = hand_px(sight.distance, cfg) / h  # robot px per canonical px, vertically
    kx = ky * max(abs(sight.aspect), cfg.min_aspect)
    # shrink by area averaging to the hand's size in the robot's frame (never enlarge here):
    # exact halvings first (OpenCV's fast path; a 640 px frame in 0.03 ms instead of 0.4 ms)
    sw, sh = min(w, max(1, round(w * kx))), min(h, max(1, round(h * ky)))
    small = frame
    while small.shape[1] % 2 == 0 and small.shape[0] % 2 == 0 and small.shape[1] >= 2 * sw and small.shape[0] >= 2 * sh:
        small = cv2.resize(small, (small.shape[1] // 2, small.shape[0] // 2), interpolation=cv2.INTER_AREA)
    if small.shape != (sh, sw):
        small = cv2.resize(small, (sw, sh), interpolation=cv2.INTER_AREA)
    rx, ry = w * kx / sw, h * ky / sh  # what the warp still scales by
    pad = math.ceil(math.hypot(cfg.width, cfg.height) / ry) + 1  # rows of arm, enough at any roll
    small = cv2.copyMakeBorder(small, 0, pad, 0, 0, cv2.BORDER_REPLICATE)  # step 3: the bottom row repeated
    # continuous image coordinates (a pixel's centre at index + 0.5): robot p = pp + R (o - pp + D (q - c))
    c, s = math.cos(roll), math.sin(roll)
    rot = np.array([[c, -s], [s, c]])
    lin = rot @ np.diag([-rx if sight.aspect < 0 else rx, ry])
    pp = np.array([cfg.width / 2, cfg.height / 2])
    o = np.array([cfg.width / 2 - f * math.tan(sight.bearing), cfg.height / 2])
    centre = np.array([sw / 2, sh / 2])  # of the hand, not of the padded image
    t = pp + rot @ (o - pp) - lin @ centre + lin @ [0.5, 0.5] - 0.5  # indices in, indices out
    cv2.warpAffine(small, np.hstack([lin, t[:, None]]), (cfg.width, cfg.height), dst=out,
                   flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    sigma = cfg.blur_px_per_m * sight.distance
    if sigma >= 0.1:  # (a smaller sigma leaves every pixel as it is)
        cv2.GaussianBlur(out, (0, 0), sigma, dst=out)


ROBOT_CAMERA = ViewConfig(sensor_width=1920, range_m=15.0, blur_px_per_m=0.1, camera_height_m=0.17, occluder_height_m=0.192,
                          hand_height_m=1.2)
"""What a simulated robot sees with (onboard perception): the Pi camera v2 in its 1920 x 1080
video mode (62.2 degrees), cropped to 160 x 120 px around the hand (a hand detector's region of
interest); the frame showing the hand is 66 px high on the sensor at 6 m, 44 px at 9 m, and
nothing is seen beyond 15 m. The camera sits 0.17 m up, another Burger's top is 0.192 m high
and the hand is held 1.2 m up (the world's `OperatorPlace.hand_height_m`): a robot hides the hand only
where the sight line runs below its top, in the first 2 % of the way."""


def sensor_px(distance: float, cfg: ViewConfig) -> float:
    """px, the hand's height on the sensor (`ViewConfig.sensor_width`; the frame's width without)."""
    width = cfg.sensor_width or cfg.width
    return (width / 2) / math.tan(math.radians(cfg.fov_deg) / 2) * cfg.hand_size_m / max(distance, 1e-9)


def seen_frame(frame: np.ndarray, sight: Sight, rng: np.random.Generator, cfg: ViewConfig = _DEFAULT) -> np.ndarray:
    """The frame the robot's classifier reads: `project` of the whole view, or with
    ``cfg.sensor_width`` a crop around the hand: the hand at most ``roi_fill`` of the crop's
    height and centred in it, at the sensor's resolution (the canonical frame shrunk by area
    averaging to the hand's ``sensor_px`` and enlarged back when the sensor resolves less than
    the crop shows), foreshortened, mirrored, rolled, blurred (``blur_px_per_m`` of the true
    distance) and noisy as `project` makes them."""
    if cfg.sensor_width is None:
        return project(frame, sight, rng, cfg)
    fill = cfg.roi_fill * cfg.height
    px = sensor_px(sight.distance, cfg)
    if sight.visible and px < fill:  # the sensor resolves fewer pixels than the crop shows
        h, w = frame.shape
        small = cv2.resize(frame, (max(1, round(w * px / h)), max(1, round(px))), interpolation=cv2.INTER_AREA)
        frame = cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)
    d_v = focal_px(cfg) * cfg.hand_size_m / fill  # where the crop's pinhole sees the hand that big
    blur = cfg.blur_px_per_m * sight.distance / d_v
    virtual = Sight(visible=sight.visible, reason=sight.reason, distance=d_v, bearing=0.0, aspect=sight.aspect)
    return project(frame, virtual, rng, cfg.model_copy(update={"blur_px_per_m": blur}))

