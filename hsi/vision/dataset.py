"""Labelled silhouette folders: finding the dataset, naming its files, reading images.

Files are `<prefix>_<NNN>.jpg` (prefixes C, fist, L, okay, palm, peace; see
`../shared/datasets/README.md`), or images in subfolders named by label. Run-time code (frame
sources, the frame bank of `hsi.vision.eyes`) reads folders through this module; splitting and
loading for training live in `hsi.vision.training.data`.

There is no `None` class on disk; `none_silhouettes` generates it as the paper does (black images,
and black images with Gaussian noise), through the same pipeline as every other frame.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from hsi import GESTURES
from hsi.vision.config import PreprocessConfig
from hsi.vision.preprocess import binarize

ENV_VAR = "HSI_DATA"
DEFAULT_RELATIVE = Path("..") / "shared" / "datasets" / "silhouettes"
IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".pgm", ".tif", ".tiff", ".webp"}

# dataset file prefixes and folder names (lower case) -> label
_ALIASES = {
    "c": "C", "fist": "Fist", "l": "L", "ok": "Ok", "okay": "Ok", "palm": "Palm", "peace": "Peace",
    "none": "None", "nothing": "None", "blank": "None",
}
_NAME = re.compile(r"^(?P<prefix>[A-Za-z]+)[_\-]?(?P<frame>\d+)$")


class DatasetError(ValueError):
    """A dataset problem a user can fix (missing folder, no images); the message is one line."""


def label_of(name: str) -> str | None:
    """'okay', 'Ok', 'palm' ... -> project label, or None if the name is no label."""
    return _ALIASES.get(name.strip().lower())


def find_data_dir(explicit: str | os.PathLike | None = None) -> Path:
    """The dataset folder: `explicit`, else $HSI_DATA, else ../shared/datasets/silhouettes relative to
    the current directory or to the repository root."""
    if explicit is not None:
        candidates, source = [Path(explicit)], "the given path"
    elif os.environ.get(ENV_VAR):
        candidates, source = [Path(os.environ[ENV_VAR])], f"${ENV_VAR}"
    else:
        repo_root = Path(__file__).resolve().parents[2]
        candidates = [Path.cwd() / DEFAULT_RELATIVE, repo_root / DEFAULT_RELATIVE]
        source = "the default location"
    for c in candidates:
        if c.is_dir():
            return c.resolve()
    raise DatasetError(
        f"silhouette dataset not found at {candidates[0]} ({source}); set {ENV_VAR}=DIR or pass a folder "
        "(scripts/download_dataset.py fetches it)"
    )


@dataclass(frozen=True)
class Sample:
    path: Path
    label: str
    frame: int  # frame number within its class (from the file name; else the sorted position)


def label_from_path(path: Path, root: Path | None = None) -> str | None:
    """Label of an image from its parent folder names (nearest first) or its file-name prefix."""
    parents = path.parent.relative_to(root).parts if root is not None and path.is_relative_to(root) else path.parent.parts[-1:]
    for part in reversed(parents):
        if (lab := label_of(part)) is not None:
            return lab
    m = _NAME.match(path.stem)
    return label_of(m.group("prefix")) if m else label_of(path.stem.split("_")[0])


def iter_images(root: Path) -> list[Path]:
    """Every image file under `root`, recursively, in sorted order."""
    return sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def list_samples(root: str | os.PathLike) -> list[Sample]:
    """Labelled images under `root` (subfolders named by label or files with dataset prefixes)."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"not a folder: {root}")
    out: list[Sample] = []
    counters: dict[str, int] = {}
    for p in iter_images(root):
        lab = label_from_path(p, root)
        if lab is None:
            continue
        m = _NAME.match(p.stem)
        counters[lab] = counters.get(lab, 0) + 1
        out.append(Sample(p, lab, int(m.group("frame")) if m else counters[lab]))
    if not out:
        raise DatasetError(f"no labelled images under {root} (expected e.g. fist_001.jpg or Fist/001.png)")
    return out


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image file as uint8 (greyscale or BGR); a clear `ValueError` if it cannot be read."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    data = np.fromfile(str(path), dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise ValueError(f"{path}: not a readable image")
    if img.dtype != np.uint8:  # 16-bit PNG and the like
        img = cv2.convertScaleAbs(img, alpha=255.0 / max(1.0, float(img.max())))
    return img


def none_silhouette(rng: np.random.Generator, cfg: PreprocessConfig = PreprocessConfig()) -> np.ndarray:
    """The paper's None class: a black frame, or a black frame with Gaussian noise (random sigma),
    thresholded like any frame. (240, 240) uint8."""
    s = cfg.silhouette_size
    if rng.random() < 0.3:
        return np.zeros((s, s), np.uint8)
    sigma = float(rng.uniform(5, 60))
    noisy = np.clip(rng.normal(float(rng.uniform(0, 30)), sigma, (s, s)), 0, 255).astype(np.uint8)
    return binarize(noisy, cfg)


def none_silhouettes(n: int, seed: int = 0, cfg: PreprocessConfig = PreprocessConfig()) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack([none_silhouette(rng, cfg) for _ in range(n)]) if n else np.zeros((0, 240, 240), np.uint8)
