"""What the gesture model sees of a hand: 21 landmarks -> one feature vector, the same whoever,
wherever, however turned. Numpy only (a robot's process imports it).

    x = features(points, handedness)              # (21, 3) frame px + z, P(right) -> (D,) float32
    X = features_batch(P, H)                      # (N, 21, 3), (N,) -> (N, D)
    c = canonical(P, H)                           # (N, 21, 3): the normalised hands themselves

Landmark order is MediaPipe's: 0 wrist; thumb 1-4 (CMC, MCP, IP, tip); index 5-8, middle 9-12,
ring 13-16, pinky 17-20 (MCP, PIP, DIP, tip).

**Normalisation** (`canonical`), in this order:

1. *Left hands are mirrored to right ones* (x -> -x) when the landmarker's handedness says left
   (P(right) < 0.5). The handedness, not the 2-D geometry, decides: the landmark model judges
   it from the whole hand's appearance, and a mirrored (selfie) camera flips the image and the
   handedness together, so either way the same hand comes out. The geometry (which side of the
   palm the thumb lies in the image) cannot tell a right palm from a left back, and it flips at
   random when the hand is seen edge on (a C or a fist from the side). A gesture is the same
   gesture on either hand, so a handedness that is wrong only flips the sign of the two signed
   blocks below (`bend2d`, `spread`; the rest do not depend on the mirror), and training mirrors
   a share of the hands without flipping their handedness so the model knows that case too.
2. *Position*: the palm's centre (mean of the wrist and the four finger MCPs) goes to the origin.
3. *Scale*: divided by the palm's size, the mean 3-D distance from the wrist to the four MCPs.
4. *In-plane rotation*: turned about the camera's axis until the wrist -> middle MCP direction
   points up the image (-y).

**Features** (`FEATURES`, the version is `FEATURE_VERSION`): angles and distances in palm sizes,
every block invariant to position, scale, in-plane rotation and mirroring (with the handedness
flipped, as a mirrored camera gives it). The canonical points themselves are not features:
leaving one set out, a model over them read 90 % of another person's photos (75 % of one set's),
against 98.3 % for these blocks alone (commit d59fd90); they learn the people, not the shapes.

| block | size | what |
|---|---|---|
| `bend3d` | 15 | the angle (/ pi) at each finger joint between its two bones, in 3-D |
| `bend2d` | 15 | the same in the image plane, signed (in the canonical, right-hand frame) |
| `tips` | 10 | the distances between every two fingertips, / palm size |
| `reach` | 5 | each fingertip's distance to the palm centre, / palm size |
| `straight` | 5 | each finger's MCP -> tip distance / the length of its bones (1 = straight) |
| `spread` | 4 | signed image-plane angles (/ pi) between neighbouring fingers' MCP -> tip directions |
| `thumb` | 3 | thumb tip to the index MCP, index PIP and middle PIP, / palm size (fist, C and ring shapes) |
"""

from __future__ import annotations

import numpy as np

FEATURE_VERSION = "lm-2"

WRIST = 0
FINGERS = ((1, 2, 3, 4), (5, 6, 7, 8), (9, 10, 11, 12), (13, 14, 15, 16), (17, 18, 19, 20))  # thumb .. pinky
TIPS = tuple(f[-1] for f in FINGERS)
MCPS = (5, 9, 13, 17)
PALM = (WRIST, *MCPS)

# each joint's (before, joint, after) points: the angle between bones before->joint and joint->after
JOINTS = tuple((WRIST if i == 0 else f[i - 1], f[i], f[i + 1]) for f in FINGERS for i in range(3))
TIP_PAIRS = tuple((a, b) for i, a in enumerate(TIPS) for b in TIPS[i + 1:])
THUMB_TO = (5, 6, 10)

FEATURES: tuple[tuple[str, int], ...] = (
    ("bend3d", 15), ("bend2d", 15), ("tips", 10), ("reach", 5), ("straight", 5),
    ("spread", 4), ("thumb", 3),
)
N_FEATURES = sum(n for _, n in FEATURES)

_EPS = 1e-9


def palm_size(points: np.ndarray) -> np.ndarray:
    """(N, 21, 3) -> (N,) mean 3-D distance from the wrist to the four finger MCPs (the points'
    own units)."""
    return np.linalg.norm(points[:, MCPS] - points[:, [WRIST]], axis=-1).mean(axis=1)


def canonical(points: np.ndarray, handedness: np.ndarray) -> np.ndarray:
    """(N, 21, 3) landmarks and (N,) P(right) -> (N, 21, 3) hands (float32 stays float32, anything
    else becomes float64), mirrored to right, centred on the palm, in palm sizes, wrist -> middle
    MCP pointing up (-y)."""
    points = np.asarray(points)
    p = np.array(points, np.float32 if points.dtype == np.float32 else np.float64, copy=True)
    p[np.asarray(handedness) < 0.5, :, 0] *= -1.0
    p -= p[:, PALM].mean(axis=1, keepdims=True)
    p /= np.maximum(palm_size(p), _EPS)[:, None, None]
    axis = p[:, 9, :2] - p[:, WRIST, :2]
    # rotate by the angle that takes `axis` to (0, -1); a hand pointing at the camera (no axis in
    # the image) is left as it is
    ang = np.where(np.linalg.norm(axis, axis=1) > 1e-6, np.arctan2(axis[:, 0], -axis[:, 1]), 0.0).astype(p.dtype)
    c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]
    x, y = p[..., 0].copy(), p[..., 1].copy()
    p[..., 0], p[..., 1] = c * x - s * y, s * x + c * y
    return p


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt((v * v).sum(-1))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(_norm(v), _EPS)[..., None]


def _signed_angle_2d(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Signed angle from u to v in the image plane (..., 2+) -> (...) in (-1, 1] (units of pi)."""
    cross = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    dot = u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1]
    return np.arctan2(cross, dot) / np.pi


def features_from_canonical(c: np.ndarray) -> np.ndarray:
    """(N, 21, 3) canonical hands -> (N, N_FEATURES) float32, blocks in `FEATURES` order."""
    before, joint, after = (np.array(ix) for ix in zip(*JOINTS))
    u, v = c[:, joint] - c[:, before], c[:, after] - c[:, joint]  # (N, 15, 3)
    bend3d = np.arccos(np.clip((_unit(u) * _unit(v)).sum(-1), -1.0, 1.0)) / np.pi
    bend2d = _signed_angle_2d(u, v)
    a, b = (np.array(ix) for ix in zip(*TIP_PAIRS))
    tips = _norm(c[:, a] - c[:, b])
    reach = _norm(c[:, TIPS])  # the palm centre is the origin
    bones = np.stack([_norm(c[:, list(f[1:])] - c[:, list(f[:-1])]).sum(-1) for f in FINGERS], 1)
    first = np.array([f[0] for f in FINGERS])
    straight = _norm(c[:, TIPS] - c[:, first]) / np.maximum(bones, _EPS)
    dirs = c[:, TIPS] - c[:, first]
    spread = _signed_angle_2d(dirs[:, :-1], dirs[:, 1:])
    thumb = _norm(c[:, [4]] - c[:, THUMB_TO])
    out = np.concatenate([bend3d, bend2d, tips, reach, straight, spread, thumb], axis=1)
    return out.astype(np.float32)


def features_batch(points: np.ndarray, handedness: np.ndarray) -> np.ndarray:
    """(N, 21, 3) landmarks (x, y frame px, z) and (N,) P(right) -> (N, N_FEATURES) float32."""
    points = np.asarray(points)
    if points.ndim != 3 or points.shape[1:] != (21, 3):
        raise ValueError(f"expected landmarks of shape (N, 21, 3), got {points.shape}")
    return features_from_canonical(canonical(points, handedness))


def features(points: np.ndarray, handedness: float) -> np.ndarray:
    """One hand's (21, 3) landmarks and P(right) -> (N_FEATURES,) float32."""
    return features_batch(np.asarray(points)[None], np.array([handedness]))[0]
