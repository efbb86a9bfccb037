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


def commands(clf: GestureClassifier, frames: list, labels: list[str], batch: int = 64) -> dict:
    """What the classifier commands on in-memory frames, under its reject rule (the figures that
    matter to a swarm): on hand frames the share `right`, `abstained` and `wrong` (another
    gesture), per class the share right; on `None` frames (no hand, or a gesture outside our
    vocabulary) `unknown_wrong`, the share that commands anything."""
    cmds = [p.gesture for i in range(0, len(frames), batch) for p in clf.predict_batch(frames[i : i + batch])]
    hand = [(c, t) for c, t in zip(cmds, labels) if t != "None"]
    none = [c for c, t in zip(cmds, labels) if t == "None"]
    n = max(1, len(hand))
    per = {g: round(sum(c == t for c, t in hand if t == g) / max(1, sum(t == g for _, t in hand)), 4)
           for g in sorted({t for _, t in hand})}
    return {"hand_frames": len(hand), "right": sum(c == t for c, t in hand) / n,
            "abstained": sum(c == "None" for c, _ in hand) / n, "wrong": sum(c not in (t, "None") for c, t in hand) / n,
            "per_class_right": per, "unknown_frames": len(none),
            "unknown_wrong": sum(c != "None" for c in none) / len(none) if none else None}
