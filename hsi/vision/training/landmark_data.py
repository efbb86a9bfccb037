"""Labelled hands as landmarks: the landmark cache of a photo set, read once, split by set.

    data = LandmarkData.load("/work/cache/rgb-hands-landmarks.npz")
    data.sets                                 # ("habul", "hands4all", ...)
    train, held = data.where(data.set != "habul"), data.where(data.set == "habul")

A cache holds, per photo, what the whole landmark pipeline (`hsi.vision.landmarks`, each photo
given whole to the palm detector, no tracking) found in it: arrays `path`, `set`, `letter`,
`label` (a name in `hsi.GESTURES`), `found`, `points` (N, 21, 3; NaN where no hand was found),
`presence`, `handedness`, `palm_score`, `box`. `build_cache` writes one from a folder of
labelled photos (`list_photos`: the rgb-hands layout, `SET/LABEL/LETTER_N.jpg`, or the project's
usual one, `LABEL/...` or `label_N.jpg`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from hsi import GESTURES
from hsi.sources import iter_images, label_from_path

NEEDED = ("path", "set", "letter", "label", "found", "points", "presence", "handedness")


@dataclass(frozen=True)
class LandmarkData:
    path: np.ndarray  # (N,) str
    set: np.ndarray  # (N,) str: the photo's set (one person or one capture)
    letter: np.ndarray  # (N,) str: the hand shape shown (ASL letter), finer than the label
    y: np.ndarray  # (N,) int: index in hsi.GESTURES
    found: np.ndarray  # (N,) bool: a hand was found
    points: np.ndarray  # (N, 21, 3) float32, NaN where none was found
    presence: np.ndarray  # (N,) float32
    handedness: np.ndarray  # (N,) float32, P(right)

    def __len__(self) -> int:
        return len(self.y)

    @property
    def sets(self) -> tuple[str, ...]:
        return tuple(sorted(set(self.set.tolist())))

    @property
    def labels(self) -> np.ndarray:
        return np.array(GESTURES)[self.y]

    def where(self, mask: np.ndarray) -> LandmarkData:
        """The photos where `mask` (bool or index array) holds."""
        return LandmarkData(**{f.name: getattr(self, f.name)[mask] for f in fields(self)})

    @classmethod
    def load(cls, path: str | Path) -> LandmarkData:
        """Read a landmark cache; a one-line `ValueError` for a missing or foreign file."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"landmark cache not found: {path} (make one with `hsi train --recognizer landmarks "
                             "--data DIR`, which writes it)")
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in NEEDED if k not in z.files]
                if missing:
                    raise ValueError(f"{path}: not a landmark cache (missing {', '.join(missing)})")
                a = {k: z[k] for k in NEEDED}
        except ValueError:
            raise
        except Exception as e:  # zipfile and numpy raise many types for a corrupt file
            raise ValueError(f"{path}: not a readable landmark cache ({type(e).__name__})") from None
        bad = sorted(set(a["label"].tolist()) - set(GESTURES))
        if bad:
            raise ValueError(f"{path}: labels {bad} are not in hsi.GESTURES")
        return cls(a["path"].astype(str), a["set"].astype(str), a["letter"].astype(str),
                   np.array([GESTURES.index(g) for g in a["label"].astype(str)], np.int64),
                   a["found"].astype(bool), a["points"].astype(np.float32), a["presence"].astype(np.float32),
                   a["handedness"].astype(np.float32))


# ASL letters of the rgb-hands sets -> our labels (../shared/datasets/rgb-hands/README.md)
LETTERS = {"A": "Fist", "S": "Fist", "B": "Palm", "C": "C", "F": "Ok", "L": "L", "V": "Peace",
           "D": "None", "I": "None", "W": "None", "Y": "None"}


@dataclass(frozen=True)
class Photo:
    path: Path
    set: str  # the first folder under the root when the photo lies deeper (rgb-hands: the person), else the root's name
    letter: str  # the hand shape: the file name's ASL letter (`A_12.jpg`), else the label
    label: str  # a name in hsi.GESTURES


def list_photos(root: str | Path) -> list[Photo]:
    """Labelled photos under `root`, sorted: the label from the folder names or the file's prefix
    (`hsi.sources.label_from_path`), else from its ASL letter (`LETTERS`). Unlabelled files are
    left out; a one-line `ValueError` when there is no folder or no labelled photo."""
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"not a folder: {root}")
    out = []
    for p in iter_images(root):
        prefix = p.stem.split("_")[0]
        letter = prefix.upper() if prefix.upper() in LETTERS else None
        label = label_from_path(p, root) or (LETTERS[letter] if letter else None)
        if label is None:
            continue
        parts = p.relative_to(root).parts
        out.append(Photo(p, parts[0] if len(parts) >= 3 else root.name, letter or label, label))
    if not out:
        raise ValueError(f"no labelled photos under {root} (expected SET/LABEL/A_1.jpg, LABEL/x.jpg or fist_1.jpg)")
    return out


def build_cache(photos: list[Photo], landmarker, out: str | Path, progress=None) -> LandmarkData:
    """Run `landmarker` (`hsi.vision.landmarks.HandLandmarker`) on every photo, each given whole
    (the track reset before it), write the cache to `out` and return it. Unreadable photos are
    left out; `progress(i, n)` after each photo."""
    from hsi.sources import read_image

    rows = []
    for i, ph in enumerate(photos):
        try:
            frame = read_image(ph.path)
        except ValueError:
            continue
        landmarker.reset()
        rows.append((ph, landmarker.find(frame)))
        if progress:
            progress(i + 1, len(photos))
    if not rows:
        raise ValueError("no readable photos")
    nan = np.full((21, 3), np.nan, np.float32)
    arrays = {
        "path": np.array([str(ph.path) for ph, _ in rows]), "set": np.array([ph.set for ph, _ in rows]),
        "letter": np.array([ph.letter for ph, _ in rows]), "label": np.array([ph.label for ph, _ in rows]),
        "found": np.array([h is not None for _, h in rows]),
        "points": np.stack([h.points if h is not None else nan for _, h in rows]).astype(np.float32),
        "presence": np.array([h.presence if h else 0.0 for _, h in rows], np.float32),
        "handedness": np.array([h.handedness if h else np.nan for _, h in rows], np.float32),
        "palm_score": np.array([h.palm_score if h else 0.0 for _, h in rows], np.float32),
        "box": np.stack([h.box if h is not None else np.full((4, 2), np.nan) for _, h in rows]).astype(np.float32),
    }
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "wb") as f:
        np.savez_compressed(f, **arrays)
    return LandmarkData.load(out)
