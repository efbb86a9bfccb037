"""Seeded, reproducible training of the gesture classifier; writes weights and a JSON manifest.

Each epoch of the fast preset draws `samples_per_epoch` training silhouettes: real dataset frames
(class-balanced, each through `random_augment`), rendered ones (with soft targets for transitions
and partial hands, see `hsi.vision.render`) and generated None frames. The paper preset instead
passes once per epoch over the paper's fixed 8-fold augmentation of every training frame.

Validation uses the held-out validation blocks (no augmentation) plus a fixed rendered set; the
test blocks are only evaluated at the end and recorded in the manifest. Training runs on
`cfg.threads` torch threads (1 by default, leaving the other core free).
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from hsi import GESTURES
from hsi.vision import render as R
from hsi.vision.training.augment import dihedral, random_augment
from hsi.vision.config import AugmentConfig, PreprocessConfig, TrainConfig
from hsi.vision.dataset import Sample, find_data_dir, list_samples, none_silhouette
from hsi.vision.training.data import load_silhouettes, split_blocks
from hsi.vision.training.metrics import accuracy, confusion, per_class
from hsi.vision.model import SqueezeNet, build_model, count_parameters
from hsi.vision.preprocess import to_input
from hsi.vision.weights import save_weights, sha256

K = len(GESTURES)


@dataclass
class Data:
    """Silhouettes (N, 240, 240) uint8 and integer labels of one split."""

    images: np.ndarray
    labels: np.ndarray
    samples: list[Sample] = field(default_factory=list)


def _data(samples: list[Sample], pre: PreprocessConfig) -> Data:
    return Data(load_silhouettes(samples, pre), np.array([GESTURES.index(s.label) for s in samples]), samples)


def rendered_set(n_per_class: int, seed: int) -> Data:
    """A fixed set of clean renderings of every gesture (None = empty frame with specks)."""
    rng = np.random.default_rng(seed)
    imgs, labels = [], []
    for i, g in enumerate(GESTURES):
        for _ in range(n_per_class):
            imgs.append(R.render(g, rng))
            labels.append(i)
    return Data(np.stack(imgs), np.array(labels))


def to_batch(sils: list[np.ndarray] | np.ndarray, size: int) -> torch.Tensor:
    """Silhouettes -> (B, 1, size, size) float tensor."""
    return torch.from_numpy(np.stack([to_input(s, size) for s in sils])[:, None])


@torch.no_grad()
def predict_probs(model: SqueezeNet, sils: np.ndarray, size: int, batch: int = 256) -> np.ndarray:
    """(N, 240, 240) silhouettes -> (N, K) probabilities."""
    model.eval()
    out = [F.softmax(model(to_batch(sils[i : i + batch], size)), dim=1).numpy() for i in range(0, len(sils), batch)]
    return np.concatenate(out) if out else np.zeros((0, K), np.float32)


def evaluate(model: SqueezeNet, data: Data, size: int) -> dict:
    """Accuracy, per-class precision/recall and the confusion matrix of `model` on `data`."""
    if len(data.labels) == 0:
        return {"accuracy": None, "n": 0}
    pred = predict_probs(model, data.images, size).argmax(1)
    m = confusion([GESTURES[i] for i in data.labels], [GESTURES[i] for i in pred])
    return {"accuracy": accuracy(m), "n": int(len(data.labels)), "per_class": per_class(m),
            "confusion": m.tolist()}


def stress_set(data: Data, seed: int = 777) -> Data:
    """`data` as a second user might show it: each image once through `random_augment` (scale,
    position, small rotation, finger width, ragged edges, wrist cut; no 90-degree rotations),
    seeded. Evaluating on it judges the second-user augmentations on held-out blocks."""
    rng = np.random.default_rng(seed)
    cfg = AugmentConfig(dihedral_p=0.0)
    return Data(np.stack([random_augment(x, rng, cfg) for x in data.images]) if len(data.labels) else data.images,
                data.labels, data.samples)


class Sampler:
    """Draws one epoch's training batches (silhouettes + soft targets), deterministic per seed."""

    def __init__(self, cfg: TrainConfig, train: Data, rng: np.random.Generator) -> None:
        self.cfg, self.train, self.rng = cfg, train, rng
        self.by_class = [np.nonzero(train.labels == k)[0] for k in range(K)]
        self.hand_classes = [k for k in range(K) if len(self.by_class[k])]

    def _real(self) -> tuple[np.ndarray, np.ndarray]:
        k = self.hand_classes[int(self.rng.integers(len(self.hand_classes)))]
        i = self.by_class[k][int(self.rng.integers(len(self.by_class[k])))]
        return random_augment(self.train.images[i], self.rng, self.cfg.augment), R.one_hot(GESTURES[k])

    def _none(self) -> tuple[np.ndarray, np.ndarray]:
        return none_silhouette(self.rng), R.one_hot("None")

    def _rendered(self) -> tuple[np.ndarray, np.ndarray]:
        img, target = R.random_training_sample(self.rng)
        if self.rng.random() < 0.5:  # a second, lighter pass: mirror, finger width, edges
            img = random_augment(img, self.rng, self.cfg.augment.model_copy(update={
                "scale": (0.9, 1.1), "shift": 0.05, "rotate_deg": 5.0, "dihedral_p": self.cfg.augment.dihedral_p / 2}))
        return img, target

    def epoch(self) -> list[tuple[np.ndarray, np.ndarray]]:
        cfg = self.cfg
        if cfg.samples_per_epoch is None or cfg.augment is None:  # the paper: every fixed variant once
            items = [(dihedral(self.train.images[i], d), R.one_hot(GESTURES[self.train.labels[i]]))
                     for i in range(len(self.train.labels)) for d in range(8)]
            items += [self._none() for _ in range(int(len(items) * cfg.none_fraction))]
        else:
            n = cfg.samples_per_epoch
            n_none, n_rend = int(n * cfg.none_fraction), int(n * cfg.rendered_fraction)
            items = ([self._none() for _ in range(n_none)] + [self._rendered() for _ in range(n_rend)]
                     + [self._real() for _ in range(n - n_none - n_rend)])
        order = self.rng.permutation(len(items))
        return [items[i] for i in order]


def _optimizer(cfg: TrainConfig, model: SqueezeNet) -> torch.optim.Optimizer:
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(model.parameters(), lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)
    return torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)


def train(cfg: TrainConfig, *, data_dir: str | Path | None = None, out: str | Path | None = "weights",
          weights_name: str = "gesture_squeezenet.pt", manifest_name: str = "manifest.json",
          pre: PreprocessConfig = PreprocessConfig(), progress: bool = True, log=print) -> dict:
    """Train with `cfg`; write `out/weights_name` and `out/manifest_name` (unless `out` is None).
    Returns the manifest dict."""
    t_start = time.perf_counter()
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(True)
    rng = np.random.default_rng(cfg.seed)
    root = find_data_dir(data_dir)
    split = split_blocks(list_samples(root), val_fraction=cfg.val_fraction, test_fraction=cfg.test_fraction,
                         block_frames=cfg.block_frames, guard_frames=cfg.guard_frames)
    log(f"data {root}: train {len(split.train)}, val {len(split.val)}, test {len(split.test)} frames")
    train_d, val_d, test_d = _data(split.train, pre), _data(split.val, pre), _data(split.test, pre)
    rend_d = rendered_set(30, seed=cfg.seed + 1000)
    size = cfg.model.input_size
    model = build_model(cfg.model)
    opt = _optimizer(cfg, model)
    sampler = Sampler(cfg, train_d, rng)
    first = sampler.epoch()
    steps_per_epoch = (len(first) + cfg.batch_size - 1) // cfg.batch_size
    sched = (torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=steps_per_epoch * cfg.epochs,
                                                 pct_start=0.2)
             if cfg.schedule == "onecycle" else None)
    history: list[dict] = []

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    columns = [TextColumn("epoch {task.fields[epoch]}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("loss {task.fields[loss]:.3f}"), TextColumn("val {task.fields[val]}"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn()]
    with Progress(*columns, disable=not progress, transient=False) as bar:
        task = bar.add_task("train", total=steps_per_epoch * cfg.epochs, epoch=f"1/{cfg.epochs}", loss=0.0, val="-")
        for epoch in range(cfg.epochs):
            items = first if epoch == 0 else sampler.epoch()
            model.train()
            losses = []
            for b in range(0, len(items), cfg.batch_size):
                chunk = items[b : b + cfg.batch_size]
                x = to_batch([c[0] for c in chunk], size)  # (B, 1, S, S)
                y = torch.from_numpy(np.stack([c[1] for c in chunk]))  # (B, K) soft targets
                y = y * (1 - cfg.label_smoothing) + cfg.label_smoothing / K
                loss = -(y * F.log_softmax(model(x), dim=1)).sum(1).mean()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                if sched is not None:
                    sched.step()
                losses.append(loss.item())
                bar.update(task, advance=1, loss=float(np.mean(losses[-50:])))
            v = evaluate(model, val_d, size)
            r = evaluate(model, rend_d, size)
            history.append({"epoch": epoch + 1, "loss": float(np.mean(losses)), "val_accuracy": v["accuracy"],
                            "rendered_accuracy": r["accuracy"]})
            vs = f"{v['accuracy']:.3f}" if v["accuracy"] is not None else "-"
            bar.update(task, epoch=f"{epoch + 1}/{cfg.epochs}", val=f"{vs} rendered {r['accuracy']:.3f}")
            if not progress:
                log(f"epoch {epoch + 1}/{cfg.epochs} loss {np.mean(losses):.4f} val {vs} rendered {r['accuracy']:.3f}")

    result = {
        "format": "hsi-gesture-manifest/1",
        "preset": cfg.name,
        "labels": list(GESTURES),
        "input_size": size,
        "parameters": count_parameters(model),
        "train_config": json.loads(cfg.model_dump_json()),
        "preprocess": json.loads(pre.model_dump_json()),
        "data": {
            "dir": str(root),
            "files": len(split.train) + len(split.val) + len(split.test),
            "split": "contiguous blocks of frame numbers",
            "train_frames": len(split.train), "val_frames": len(split.val), "test_frames": len(split.test),
            "val_blocks": _ranges(split.val), "test_blocks": _ranges(split.test),
            "generated": "None frames (black, black + Gaussian noise) and rendered silhouettes (hsi.vision.render)",
        },
        "val": evaluate(model, val_d, size),
        "test": evaluate(model, test_d, size),
        "rendered": evaluate(model, rend_d, size),
        "val_second_user_stress": evaluate(model, stress_set(val_d), size),
        "history": history,
        "train_seconds": round(time.perf_counter() - t_start, 1),
        "torch": torch.__version__,
        "python": platform.python_version(),
    }
    result["val_per_class_accuracy"] = {k: v["recall"] for k, v in result["val"].get("per_class", {}).items()
                                        if v["support"] > 0}
    if out is not None:
        out = Path(out)
        wpath = save_weights(model, out / weights_name, pre)
        result["weights"] = {"file": wpath.name, "sha256": sha256(wpath), "bytes": wpath.stat().st_size,
                             "dtype": "float16, BatchNorm fused"}
        (out / manifest_name).write_text(json.dumps(result, indent=2) + "\n")
    return result


def _ranges(samples: list[Sample]) -> dict[str, list[list[int]]]:
    """{label: [[first, last], ...]} frame-number runs of `samples`."""
    out: dict[str, list[list[int]]] = {}
    for lab in GESTURES:
        frames = sorted(s.frame for s in samples if s.label == lab)
        runs: list[list[int]] = []
        for f in frames:
            if runs and f == runs[-1][1] + 1:
                runs[-1][1] = f
            else:
                runs.append([f, f])
        if runs:
            out[lab] = runs
    return out
