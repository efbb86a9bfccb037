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

import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from hsi import GESTURES
from hsi.sources import iter_images, label_from_path

RGB_ENV = "HSI_RGB_HANDS"
RGB_RELATIVE = Path("..") / "shared" / "datasets" / "rgb-hands"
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
    def load(cls, path: str | Path, variants: tuple[str, ...] = ("colour",)) -> LandmarkData:
        """Read a landmark cache; a one-line `ValueError` for a missing or foreign file. A cache
        with a `variant` column (each photo as stored, "colour", and as a greyscale frame, "grey")
        gives the rows of `variants`."""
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
                if "variant" in z.files:
                    keep = np.isin(z["variant"].astype(str), variants)
                    a = {k: v[keep] for k, v in a.items()}
        except ValueError:
            raise
        except Exception as e:  # zipfile and numpy raise many types for a corrupt file
            raise ValueError(f"{path}: not a readable landmark cache ({type(e).__name__})") from None
        bad = sorted(set(a["label"].astype(str).tolist()) - set(GESTURES))
        if bad:
            raise ValueError(f"{path}: labels {bad} are not in hsi.GESTURES")
        return from_arrays(a)


def find_rgb_hands(explicit: str | os.PathLike | None = None) -> Path:
    """The colour photo folder: `explicit`, else $HSI_RGB_HANDS, else ../shared/datasets/rgb-hands
    relative to the current directory or the repository root. A one-line `ValueError` if absent."""
    if explicit is not None:
        candidates = [Path(explicit)]
    elif os.environ.get(RGB_ENV):
        candidates = [Path(os.environ[RGB_ENV])]
    else:
        candidates = [Path.cwd() / RGB_RELATIVE, Path(__file__).resolve().parents[3] / RGB_RELATIVE]
    for c in candidates:
        if c.is_dir():
            return c.resolve()
    raise ValueError(f"colour hand photos not found at {candidates[0]}; pass a folder or set {RGB_ENV}=DIR")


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


def read_hands(photos: list[Photo], landmarker, progress=None) -> tuple[dict[str, np.ndarray], list[str]]:
    """Run `landmarker` (`hsi.vision.landmarks.HandLandmarker`) on every photo, each given whole
    (the track reset before it) -> (the cache's arrays, one error line per unreadable photo, which
    is left out). `progress(i, n)` after each photo."""
    from hsi.sources import read_image

    rows, errors = [], []
    for i, ph in enumerate(photos):
        try:
            frame = read_image(ph.path)
        except ValueError as e:
            errors.append(str(e))
            continue
        landmarker.reset()
        rows.append((ph, landmarker.find(frame)))
        if progress:
            progress(i + 1, len(photos))
    nan = np.full((21, 3), np.nan, np.float32)
    return {
        "path": np.array([str(ph.path) for ph, _ in rows], dtype=str), "set": np.array([ph.set for ph, _ in rows], dtype=str),
        "letter": np.array([ph.letter for ph, _ in rows], dtype=str),
        "label": np.array([ph.label for ph, _ in rows], dtype=str),
        "found": np.array([h is not None for _, h in rows], bool),
        "points": np.array([h.points if h is not None else nan for _, h in rows], np.float32).reshape(-1, 21, 3),
        "presence": np.array([h.presence if h else 0.0 for _, h in rows], np.float32),
        "handedness": np.array([h.handedness if h else np.nan for _, h in rows], np.float32),
        "palm_score": np.array([h.palm_score if h else 0.0 for _, h in rows], np.float32),
        "box": np.array([h.box if h is not None else np.full((4, 2), np.nan) for _, h in rows],
                        np.float32).reshape(-1, 4, 2),
    }, errors


def from_arrays(a: dict[str, np.ndarray]) -> LandmarkData:
    """LandmarkData from a cache's arrays."""
    return LandmarkData(a["path"].astype(str), a["set"].astype(str), a["letter"].astype(str),
                        np.array([GESTURES.index(g) for g in a["label"].astype(str)], np.int64),
                        a["found"].astype(bool), a["points"].astype(np.float32), a["presence"].astype(np.float32),
                        a["handedness"].astype(np.float32))


def build_cache(photos: list[Photo], landmarker, out: str | Path, progress=None) -> LandmarkData:
    """`read_hands` of every photo, written to the cache `out`; returns it."""
    arrays, _ = read_hands(photos, landmarker, progress)
    if not len(arrays["path"]):
        raise ValueError("no readable photos")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "wb") as f:
        np.savez_compressed(f, **arrays)
    return from_arrays(arrays)


def default_cache(root: Path) -> Path:
    """Where `load_or_build` keeps a folder's landmark cache: runs/landmarks/FOLDER-landmarks.npz."""
    return Path("runs") / "landmarks" / f"{Path(root).name}-landmarks.npz"


def load_or_build(root: str | Path, cache: str | Path | None = None, log=None) -> tuple[LandmarkData, Path]:
    """The landmark cache of the photos under `root` (`cache`, default `default_cache(root)`),
    made with the shipped landmarker (one thread, no tracking) when it is not there yet."""
    cache = Path(cache) if cache is not None else default_cache(Path(root))
    if cache.is_file():
        return LandmarkData.load(cache), cache
    from hsi.vision.landmarks import load_landmarker

    if log:
        log(f"reading the hands of {root} into {cache} (once)")
    return build_cache(list_photos(root), load_landmarker(threads=1, tracking=False), cache), cache
