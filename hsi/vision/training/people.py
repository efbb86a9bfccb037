"""The real hands we have, one set per person, each split into train / val / test by blocks.

| set | person, pipeline | classes | held out |
|---|---|---|---|
| `kojak` | the paper's training subject: background subtraction, 640x576, arm off the bottom edge | all six | the shipped split: contiguous 24-frame blocks (`hsi.vision.training.data.split_blocks`) |
| `emojinator` | HSV skin mask, hand cropped to its box, 50x50, wrist on the bottom edge | no `C`; `None` = six unknown gestures | contiguous blocks of each capture (one per original class) |
| `stes` | pre-segmented 64x64, hands rotated in every direction | no `C`, no `Ok`; `None` = thumb, three, four | the dataset's own test files; val: blocks of its train files |

`None` frames of `other-hands/` are hands showing a gesture outside our vocabulary: the right
answer is no command. Consecutive file numbers are near-identical video frames, so every split is
by contiguous blocks of numbers, never at random. Sets that are not on the machine are skipped
(`available_sets`); `kojak` is required where the training data is.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from hsi import GESTURES
from hsi.sources import iter_images, label_of
from hsi.vision.dataset import Sample, find_data_dir, list_samples
from hsi.vision.training.data import Split, split_blocks

OTHER_ENV = "HSI_OTHER_HANDS"
OTHER_RELATIVE = Path("..") / "shared" / "datasets" / "other-hands"
OTHER_SETS = ("emojinator", "stes")
_EMOJI = re.compile(r"^g(?P<cls>\d+)_(?P<n>\d+)$")
_STES = re.compile(r"^(?P<part>train|test)_(?P<n>\d+)_(?P<cls>\w+)$")


@dataclass(frozen=True)
class PersonSet:
    """One person's frames: `split` by blocks, and the classes the set has."""

    name: str
    root: Path
    split: Split

    @property
    def classes(self) -> list[str]:
        return [g for g in GESTURES if any(s.label == g for s in self.split.train + self.split.test)]


def find_other_hands(explicit: str | os.PathLike | None = None) -> Path | None:
    """The `other-hands` folder: `explicit`, else $HSI_OTHER_HANDS, else beside the silhouettes
    (../shared/datasets/other-hands); None when it is not on this machine."""
    if explicit is not None:
        return Path(explicit) if Path(explicit).is_dir() else None
    if os.environ.get(OTHER_ENV):
        p = Path(os.environ[OTHER_ENV])
        return p if p.is_dir() else None
    repo_root = Path(__file__).resolve().parents[3]
    for c in (Path.cwd() / OTHER_RELATIVE, repo_root / OTHER_RELATIVE):
        if c.is_dir():
            return c.resolve()
    try:  # beside the silhouettes wherever those are
        c = find_data_dir().parent / "other-hands"
        return c if c.is_dir() else None
    except ValueError:
        return None


def _blocks(runs: dict[tuple[str, str], list[Sample]], val_fraction: float, test_fraction: float,
            block: int, guard: int) -> Split:
    """Split each capture (label, original class) by contiguous blocks of its frame numbers."""
    train: list[Sample] = []
    val: list[Sample] = []
    test: list[Sample] = []
    for (_label, _cls), samples in sorted(runs.items()):
        s = split_blocks(samples, val_fraction=val_fraction, test_fraction=test_fraction,
                         block_frames=block, guard_frames=guard)
        train += s.train
        val += s.val
        test += s.test
    return Split(train, val, test)


def emojinator(root: Path) -> PersonSet:
    """Blocks of 60 frames per original class (1200 frames each): 10 % val, 15 % test."""
    runs: dict[tuple[str, str], list[Sample]] = {}
    for p in iter_images(root):
        lab, m = label_of(p.parent.name), _EMOJI.match(p.stem)
        if lab is None or m is None:
            continue
        runs.setdefault((lab, m["cls"]), []).append(Sample(p, lab, int(m["n"])))
    return PersonSet("emojinator", root, _blocks(runs, 0.1, 0.15, 60, 5))


def stes(root: Path) -> PersonSet:
    """The dataset's own test files are the test split; val: blocks of 40 of its train files."""
    train_runs: dict[tuple[str, str], list[Sample]] = {}
    test: list[Sample] = []
    for p in iter_images(root):
        lab, m = label_of(p.parent.name), _STES.match(p.stem)
        if lab is None or m is None:
            continue
        s = Sample(p, lab, int(m["n"]))
        if m["part"] == "test":
            test.append(s)
        else:
            train_runs.setdefault((lab, m["cls"]), []).append(s)
    part = _blocks(train_runs, 0.1, 0.0, 40, 0)
    return PersonSet("stes", root, Split(part.train, part.val, test))


def kojak(root: str | Path | None = None, *, val_fraction: float = 0.1, test_fraction: float = 0.1,
          block: int = 24, guard: int = 3) -> PersonSet:
    """The training subject (the silhouettes), split as the shipped model was trained."""
    r = find_data_dir(root)
    return PersonSet("kojak", r, split_blocks(list_samples(r), val_fraction=val_fraction,
                                              test_fraction=test_fraction, block_frames=block, guard_frames=guard))


def available_sets(data_dir: str | Path | None = None, other_dir: str | Path | None = None,
                   names: tuple[str, ...] | None = None) -> list[PersonSet]:
    """Every set on this machine (kojak first), or those of `names`; a named set that is missing
    is a one-line `ValueError`."""
    out: list[PersonSet] = []
    want = names or ("kojak",) + OTHER_SETS
    unknown = [n for n in want if n not in ("kojak",) + OTHER_SETS]
    if unknown:
        raise ValueError(f"unknown hand set(s) {unknown}; known: kojak, {', '.join(OTHER_SETS)}")
    if "kojak" in want:
        out.append(kojak(data_dir))
    other = find_other_hands(other_dir)
    for name in OTHER_SETS:
        if name not in want:
            continue
        if other is None or not (other / name).is_dir():
            if names:
                raise ValueError(f"hand set {name!r} not found (other-hands folder: {other}); set {OTHER_ENV}")
            continue
        out.append({"emojinator": emojinator, "stes": stes}[name](other / name))
    return out
