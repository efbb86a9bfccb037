"""The silhouette dataset: finding it, listing its labelled frames, generated None frames.

Files are `<prefix>_<NNN>.jpg` (prefixes C, fist, L, okay, palm, peace; see
`../shared/datasets/README.md`), or images in subfolders named by label. Run-time code (the frame
bank of `hsi.vision.eyes`) reads folders through this module; the block split and loading for
training live in `hsi.vision.training.data`.

There is no `None` class on disk; `none_silhouettes` generates it as the paper does (black images,
and black images with Gaussian noise), through the same pipeline as every other frame.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hsi import GESTURES
from hsi.sources import frame_number, iter_images, label_from_path, read_image
from hsi.vision.config import PreprocessConfig
from hsi.vision.preprocess import binarize

ENV_VAR = "HSI_DATA"
DEFAULT_RELATIVE = Path("..") / "shared" / "datasets" / "silhouettes"

class DatasetError(ValueError):
    """A dataset problem a user can fix (missing folder, no images); the message is one line."""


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
        counters[lab] = counters.get(lab, 0) + 1
        number = frame_number(p)
        out.append(Sample(p, lab, number if number is not None else counters[lab]))
    if not out:
        raise DatasetError(f"no labelled images under {root} (expected e.g. fist_001.jpg or Fist/001.png)")
    return out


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
