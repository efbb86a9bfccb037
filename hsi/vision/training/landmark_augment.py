"""Augmenting hands as landmarks, and making hands that mean "no command" from real ones.

Every function takes canonical hands (`hsi.vision.landmarks.features.canonical`: (N, 21, 3),
mirrored to right, palm-centred, in palm sizes, turned upright) and a numpy Generator, and
returns new (N, 21, 3) hands, which `features_batch(hands, ones)` reads. Position, scale and
in-plane rotation need no augmenting: the features do not see them.

What a real other person or camera changes, and so what `augment` draws:

| function | what it imitates |
|---|---|
| `turn` | the hand turned towards or away from the camera (about the image's x and y axes) |
| `bend` | each joint bent a little more or less (how tight a fist, how curved a C) |
| `bones` | other proportions: each finger's bones longer or shorter |
| `depth` | the landmark model's depth (z) estimate stretched or squashed |
| `jitter` | the landmark model's noise on every point |
| `mirror` | a handedness the landmark model got wrong (the hand mirrored, its handedness not) |

Hands that give no command (label None), made from the training hands of the same set:

* `transplant`: fingers put together from other photos of the same person into finger patterns
  that are none of our gestures (index and pinky up, middle finger alone, three fingers ...), see
  `NONE_PATTERNS`; the ASL letters of the rgb-hands sets say which finger is up in which photo
  (`FINGER_STATES`).
* `between`: the hand half-way between two of our gestures (a hand changing its shape), which
  must not command either.
"""

from __future__ import annotations

from itertools import product

import numpy as np

from hsi.vision.landmarks.features import FINGERS, WRIST

# Each letter's fingers (thumb, index, middle, ring, pinky): E extended, F folded, ? neither or
# unsure (a curve, a ring, a thumb beside the fist). From the ASL alphabet the sets show, and for
# hands known only by their label (`hsi adapt`'s frames), from the label.
FINGER_STATES = {
    "A": "?FFFF", "S": "FFFFF", "B": "FEEEE", "C": "?????", "F": "??EEE", "L": "EEFFF", "V": "FEEFF",
    "D": "?E???", "I": "FFFFE", "W": "?EEEF", "Y": "EFFFE",
    "Fist": "?FFFF", "Palm": "FEEEE", "Ok": "??EEE", "Peace": "FEEFF",
}
# index-to-pinky patterns a gesture (or its neighbour) has: Fist, Palm, L, Peace, Ok (a loose ring)
_GESTURE_FINGERS = {"FFFF", "EEEE", "EFFF", "EEFF", "FEEE"}
# synthetic None patterns: finger patterns no gesture has, with the thumb either way, and the
# index alone with the thumb folded (ASL D: L without its thumb)
NONE_PATTERNS = tuple(t + f for f in map("".join, product("EF", repeat=4)) if f not in _GESTURE_FINGERS
                      for t in "EF") + ("FEFFF",)


def _rodrigues(v: np.ndarray, k: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rotate vectors v (N, M, 3) about unit axes k (N, 3) by angles theta (N,) (radians)."""
    theta = theta.astype(v.dtype)[:, None, None]
    k = np.broadcast_to(k[:, None, :], v.shape)
    return v * np.cos(theta) + _cross(k, v) * np.sin(theta) + k * (k * v).sum(-1, keepdims=True) * (1 - np.cos(theta))


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Cross product along the last axis (np.cross is several times slower on small vectors)."""
    return np.stack([u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1], u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
                     u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]], -1)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.sqrt((v * v).sum(-1, keepdims=True)), 1e-9)


def turn(c: np.ndarray, rng: np.random.Generator, max_deg: float) -> np.ndarray:
    """Turn each hand about the image's x axis and then its y axis, by up to `max_deg` each way."""
    n = len(c)
    ax, ay = (np.radians(rng.uniform(-max_deg, max_deg, n)) for _ in range(2))
    out = _rodrigues(c, np.tile(np.array([1, 0, 0], c.dtype), (n, 1)), ax)
    return _rodrigues(out, np.tile(np.array([0, 1, 0], c.dtype), (n, 1)), ay)


def bend(c: np.ndarray, rng: np.random.Generator, sigma_deg: float) -> np.ndarray:
    """Bend every joint by a normal angle (`sigma_deg`), in the plane its two bones span (for a
    straight finger, about the palm's width)."""
    out = c.copy()
    width = out[:, 5] - out[:, 17]  # index MCP - pinky MCP
    for f in FINGERS:
        chain = (WRIST, *f)
        for j in range(1, 4):  # joints f[0], f[1], f[2]: rotate what lies beyond them
            a, p, b = chain[j - 1], chain[j], chain[j + 1]
            u, v = out[:, p] - out[:, a], out[:, b] - out[:, p]
            axis = _cross(u, v)
            lateral = width - _unit(u) * (width * _unit(u)).sum(-1, keepdims=True)
            weak = np.linalg.norm(axis, axis=-1) < 0.1 * np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1)
            axis = _unit(np.where(weak[:, None], lateral, axis))
            theta = np.radians(rng.normal(0.0, sigma_deg, len(c)))
            beyond = list(chain[j + 1:])
            out[:, beyond] = out[:, [p]] + _rodrigues(out[:, beyond] - out[:, [p]], axis, theta)
    return out


def bones(c: np.ndarray, rng: np.random.Generator, spread: float) -> np.ndarray:
    """Scale each finger's bones by a factor in 1 +- `spread`, from its base joint outwards."""
    out = c.copy()
    for f in FINGERS:
        s = rng.uniform(1 - spread, 1 + spread, len(c)).astype(c.dtype)[:, None]
        for j in range(1, 4):
            out[:, f[j]] = out[:, f[j - 1]] + s * (c[:, f[j]] - c[:, f[j - 1]])
    return out


def depth(c: np.ndarray, rng: np.random.Generator, lo: float, hi: float) -> np.ndarray:
    """Multiply each hand's z by a factor drawn in [lo, hi]."""
    out = c.copy()
    out[..., 2] *= rng.uniform(lo, hi, len(c)).astype(c.dtype)[:, None]
    return out


def jitter(c: np.ndarray, rng: np.random.Generator, sigma_xy: float, sigma_z: float) -> np.ndarray:
    """Add normal noise to every point (palm sizes)."""
    return c + (rng.normal(0.0, 1.0, c.shape) * np.array([sigma_xy, sigma_xy, sigma_z])).astype(c.dtype)


def mirror(c: np.ndarray, rng: np.random.Generator, p: float) -> np.ndarray:
    """Mirror a share `p` of the hands (x -> -x) and leave their handedness: a wrong handedness."""
    out = c.copy()
    out[rng.random(len(c)) < p, :, 0] *= -1.0
    return out


def _states(letters: np.ndarray) -> np.ndarray:
    """(N,) letters -> (N, 5) finger states ('E', 'F', '?'), '?' for a letter not in the table."""
    return np.array([list(FINGER_STATES.get(str(x), "?????")) for x in letters])


def transplant(c: np.ndarray, letters: np.ndarray, groups: np.ndarray, rng: np.random.Generator,
               n: int) -> np.ndarray:
    """`n` hands in `NONE_PATTERNS`: a random hand keeps its palm, and each finger is taken (as
    it lies from its base joint) from a hand of the same group (person) that holds that finger
    in the pattern's state. Fewer than `n` when a group lacks a finger state."""
    states = _states(letters)
    who = rng.integers(0, len(c), n)
    want = np.array([list(p) for p in NONE_PATTERNS])[rng.integers(0, len(NONE_PATTERNS), n)]  # (n, 5)
    out, ok = c[who].copy(), np.ones(n, bool)
    for k, f in enumerate(FINGERS):
        beyond = list(f[1:])
        for g in np.unique(groups[who]):
            for st in "EF":
                sel = np.flatnonzero((groups[who] == g) & (want[:, k] == st))
                donors = np.flatnonzero((groups == g) & (states[:, k] == st))
                if len(sel) == 0:
                    continue
                if len(donors) == 0:
                    ok[sel] = False
                    continue
                d = c[rng.choice(donors, len(sel))]
                out[sel[:, None], beyond] = out[sel, f[0]][:, None] + d[:, beyond] - d[:, [f[0]]]
    return out[ok]


def between(c: np.ndarray, y: np.ndarray, groups: np.ndarray, rng: np.random.Generator, n: int,
            t_range: tuple[float, float], none: int) -> np.ndarray:
    """`n` hands part-way (t in `t_range`) from one gesture to another of the same group (person):
    the points interpolated, a hand changing shape. Hands labelled `none` are not used."""
    ok = np.flatnonzero(y != none)
    start = rng.choice(ok, n) if len(ok) else np.zeros(0, int)
    end = np.full(n, -1)
    for g in np.unique(groups[start]):
        for lab in np.unique(y[start]):
            sel = np.flatnonzero((groups[start] == g) & (y[start] == lab))
            partners = ok[(groups[ok] == g) & (y[ok] != lab)]
            if len(sel) and len(partners):
                end[sel] = rng.choice(partners, len(sel))
    start, end = start[end >= 0], end[end >= 0]
    t = rng.uniform(*t_range, len(start)).astype(c.dtype)[:, None, None]
    return (1 - t) * c[start] + t * c[end]
