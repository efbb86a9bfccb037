"""Evaluate a `GestureClassifier` on labelled images: a folder, or the dataset's held-out blocks."""

from __future__ import annotations

from pathlib import Path


from hsi.vision.classifier import GestureClassifier
from hsi.vision.config import TrainConfig
from hsi.vision.dataset import Sample, find_data_dir, list_samples
from hsi.sources import read_image
from hsi.vision.training.data import split_blocks
from hsi.vision.training.metrics import accuracy, confusion, per_class


def evaluate_samples(clf: GestureClassifier, samples: list[Sample], source: str, batch: int = 64) -> dict:
    """Metrics dict of the model's own labels (before the reject rule): accuracy, per_class,
    confusion (rows true), n, errors (unreadable files); and what the reject rule makes of them:
    `abstained` (share of frames without a command) and `command_wrong` (share commanding another
    gesture)."""
    true, pred, cmds, errors = [], [], [], []
    for i in range(0, len(samples), batch):
        imgs, labs = [], []
        for s in samples[i : i + batch]:
            try:
                imgs.append(read_image(s.path))
                labs.append(s.label)
            except ValueError as e:
                errors.append(str(e))
        true += labs
        preds = clf.predict_batch(imgs)
        pred += [p.raw for p in preds]
        cmds += [p.gesture for p in preds]
    m = confusion(true, pred)
    n = max(1, len(true))
    return {"source": source, "n": len(true), "accuracy": accuracy(m), "per_class": per_class(m),
            "confusion": m.tolist(), "errors": errors,
            "abstained": sum(c == "None" and t != "None" for c, t in zip(cmds, true)) / n,
            "command_wrong": sum(c not in (t, "None") for c, t in zip(cmds, true)) / n}


def evaluate_folder(clf: GestureClassifier, root: str | Path) -> dict:
    return evaluate_samples(clf, list_samples(root), str(root))


def heldout_split(data_dir: str | Path | None = None, cfg: TrainConfig = TrainConfig()):
    """The block split the shipped model was trained with (same parameters -> same blocks)."""
    root = find_data_dir(data_dir)
    return root, split_blocks(list_samples(root), val_fraction=cfg.val_fraction, test_fraction=cfg.test_fraction,
                              block_frames=cfg.block_frames, guard_frames=cfg.guard_frames)


def evaluate_heldout(clf: GestureClassifier, data_dir: str | Path | None = None, which: str = "test") -> dict:
    """Metrics on the held-out `which` ("test" or "val") blocks of the dataset."""
    root, split = heldout_split(data_dir)
    samples = getattr(split, which)
    return evaluate_samples(clf, samples, f"{root} ({which} blocks)")


def evaluate_frames(predict_batch, frames: list, labels: list[str], batch: int = 64) -> dict:
    """Metrics of `predict_batch(frames) -> [label, ...]` on in-memory frames (a shift suite)."""
    pred: list[str] = []
    for i in range(0, len(frames), batch):
        pred += list(predict_batch(frames[i : i + batch]))
    m = confusion(labels, pred)
    return {"n": len(labels), "accuracy": accuracy(m), "per_class": per_class(m), "confusion": m.tolist()}
