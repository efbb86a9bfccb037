"""Seeded, reproducible training of the gesture classifier; writes weights and a JSON manifest.

Every training sample is a *frame* that goes through `hsi.vision.preprocess.preprocess`, the very
function the classifier calls at run time, so the model sees in training exactly what it will see
live. Each epoch of the fast preset draws `samples_per_epoch` frames: real dataset frames
(class-balanced; a share exactly as captured, the rest through `augment.other_pipeline`), rendered
hands of varied anatomy (with soft targets for transitions and partial hands, see
`hsi.vision.render`) and frames without a hand. The paper preset instead passes once per epoch over
the paper's fixed 8-fold augmentation of every training frame.

Validation uses the held-out validation blocks (no augmentation) plus a fixed rendered set; the
test blocks are only evaluated at the end and recorded in the manifest, with the validation blocks
through the shift suites of `hsi.vision.training.shift`. Training runs on `cfg.threads` torch
threads (1 by default, leaving the other core free).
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
from hsi.vision.config import PreprocessConfig, TrainConfig
from hsi.vision.dataset import Sample
from hsi.sources import read_image
from hsi.vision.model import SqueezeNet, build_model, count_parameters
from hsi.vision.preprocess import preprocess, reduce
from hsi.vision.training.augment import binary, dihedral, none_frame, other_pipeline, partial
from hsi.vision.training.framing import arm_down
from hsi.vision.training.people import OTHER_ENV, OTHER_SETS, PersonSet, available_sets, kojak
from hsi.vision.training.metrics import accuracy, confusion, per_class
from hsi.vision.weights import save_weights, sha256

K = len(GESTURES)
_NONE = GESTURES.index("None")


@dataclass
class Data:
    """Frames (any sizes; dataset frames already `reduce`d, which the pipeline would do first
    anyway) and integer labels of one split."""

    frames: list[np.ndarray]
    labels: np.ndarray
    samples: list[Sample] = field(default_factory=list)
    person: np.ndarray | None = None  # index of each frame's person (None: all one person, 0)

    def persons(self) -> np.ndarray:
        return self.person if self.person is not None else np.zeros(len(self.labels), np.int64)


def load_frames(samples: list[Sample], pre: PreprocessConfig = PreprocessConfig(), person: int = 0) -> Data:
    """The samples' images, reduced as the pipeline's first step reduces them."""
    return Data([reduce(read_image(s.path), pre) for s in samples],
                np.array([GESTURES.index(s.label) for s in samples], dtype=np.int64), samples,
                np.full(len(samples), person, np.int64))


def concat(parts: list[Data]) -> Data:
    """Several people's frames as one training set (each keeps its person index)."""
    return Data([f for d in parts for f in d.frames],
                np.concatenate([d.labels for d in parts]) if parts else np.zeros(0, np.int64),
                [s for d in parts for s in d.samples],
                np.concatenate([d.persons() for d in parts]) if parts else np.zeros(0, np.int64))


def rendered_set(n_per_class: int, seed: int) -> Data:
    """A fixed set of rendered camera frames of every hand gesture (training anatomies) and of
    frames without a hand."""
    rng = np.random.default_rng(seed)
    frames, labels = [], []
    for i, g in enumerate(GESTURES):
        for _ in range(n_per_class):
            frames.append(R.render_frame(g, rng, anatomy=R.TRAIN_ANATOMY.sample(rng)) if g != "None" else none_frame(rng))
            labels.append(i)
    return Data(frames, np.array(labels, dtype=np.int64))


def model_inputs(frames: list[np.ndarray], size: int, pre: PreprocessConfig) -> np.ndarray:
    """Frames -> (B, 1, size, size) float32 through the shared pipeline (as the classifier does)."""
    if not frames:
        return np.zeros((0, 1, size, size), np.float32)
    return np.stack([preprocess(f, size, pre) for f in frames])[:, None]


@torch.no_grad()
def predict_probs(model: SqueezeNet, frames: list[np.ndarray], size: int, pre: PreprocessConfig,
                  batch: int = 256) -> np.ndarray:
    """Frames -> (N, K) probabilities."""
    model.eval()
    out = [F.softmax(model(torch.from_numpy(model_inputs(frames[i : i + batch], size, pre))), dim=1).numpy()
           for i in range(0, len(frames), batch)]
    return np.concatenate(out) if out else np.zeros((0, K), np.float32)


def evaluate(model: SqueezeNet, data: Data, size: int, pre: PreprocessConfig) -> dict:
    """Accuracy, per-class precision/recall and the confusion matrix of `model` on `data`."""
    if len(data.labels) == 0:
        return {"accuracy": None, "n": 0}
    pred = predict_probs(model, data.frames, size, pre).argmax(1)
    m = confusion([GESTURES[i] for i in data.labels], [GESTURES[i] for i in pred])
    return {"accuracy": accuracy(m), "n": int(len(data.labels)), "per_class": per_class(m),
            "confusion": m.tolist()}


def _soft(gesture: str, visible: float) -> np.ndarray:
    """A hand mostly out of view is None, mostly in view the gesture, a blend in between."""
    w = float(np.clip((visible - 0.35) / 0.45, 0.0, 1.0))
    return w * R.one_hot(gesture) + (1.0 - w) * R.one_hot("None")


class Sampler:
    """Draws one epoch of training frames with soft targets; deterministic per seed. `sample()`
    returns (frame, target); `epoch()` returns the model inputs, computed by `model_inputs`."""

    def __init__(self, cfg: TrainConfig, train: Data, rng: np.random.Generator,
                 pre: PreprocessConfig = PreprocessConfig()) -> None:
        self.cfg, self.train, self.rng, self.pre = cfg, train, rng, pre
        person = train.persons()
        self.by_class = [np.nonzero(train.labels == k)[0] for k in range(K)]
        self.hand_classes = [k for k in range(K) if k != _NONE and len(self.by_class[k])]
        # per gesture: [(person, that person's frames of it)], person 0 (kojak) first
        self.by_person = {k: [(int(p), self.by_class[k][person[self.by_class[k]] == p])
                              for p in np.unique(person[self.by_class[k]])] for k in self.hand_classes}
        self.unknown = self.by_class[_NONE]  # real hands showing a gesture outside our vocabulary

    def _pick(self) -> tuple[int, np.ndarray]:
        """A gesture (uniform), then a person who shows it: kojak `1 - other_people_share` of the
        time when others show it too, the others evenly."""
        k = self.hand_classes[int(self.rng.integers(len(self.hand_classes)))]
        people = self.by_person[k]
        if len(people) == 1:
            idx = people[0][1]
        elif people[0][0] == 0 and self.rng.random() >= self.cfg.other_people_share:
            idx = people[0][1]
        else:
            others = [ix for p, ix in people if p != 0] or [people[0][1]]
            idx = others[int(self.rng.integers(len(others)))]
        return k, self.train.frames[idx[int(self.rng.integers(len(idx)))]]

    def _augmented(self, frame: np.ndarray) -> np.ndarray:
        if self.rng.random() < self.cfg.augment.clean_p:
            return frame
        return other_pipeline(arm_down(binary(frame)), self.rng, self.cfg.augment)

    def real(self) -> tuple[np.ndarray, np.ndarray]:
        k, frame = self._pick()
        return self._augmented(frame), R.one_hot(GESTURES[k])

    def unknown_hand(self) -> tuple[np.ndarray, np.ndarray]:
        """A real hand showing a gesture that is not ours: no command."""
        if not len(self.unknown):
            return self.none()
        frame = self.train.frames[self.unknown[int(self.rng.integers(len(self.unknown)))]]
        return self._augmented(frame), R.one_hot("None")

    def none(self) -> tuple[np.ndarray, np.ndarray]:
        if self.hand_classes and self.rng.random() < 0.3:  # a real hand sliding out of view
            k, frame = self._pick()
            img, visible = partial(arm_down(binary(frame)), self.rng)
            if self.rng.random() < 0.3:
                img = np.ascontiguousarray(np.rot90(img, int(self.rng.integers(1, 4))))
            return img, _soft(GESTURES[k], visible)
        return none_frame(self.rng), R.one_hot("None")

    def rendered(self) -> tuple[np.ndarray, np.ndarray]:
        rng, anatomy = self.rng, R.TRAIN_ANATOMY.sample(self.rng)
        if rng.random() < 0.55:
            g = R.HAND_GESTURES[int(rng.integers(len(R.HAND_GESTURES)))]
            img, target = R.render_frame(g, rng, anatomy=anatomy), R.one_hot(g)
        else:  # transitions and partial hands, with soft targets
            img, target = R.random_training_sample(rng, anatomy=anatomy)
            if rng.random() < 0.25:
                img = np.ascontiguousarray(np.rot90(img, int(rng.integers(1, 4))))
        if rng.random() < 0.4:
            img = other_pipeline(img, rng, self.cfg.augment.model_copy(update={"tight_p": 0.15, "frame_p": 0.15,
                                                                               "edge_p": 0.0, "wrist_cut_p": 0.05}))
        return img, target

    def sample(self, kind: str) -> tuple[np.ndarray, np.ndarray]:
        return {"real": self.real, "none": self.none, "rendered": self.rendered, "unknown": self.unknown_hand}[kind]()

    def epoch(self) -> tuple[np.ndarray, np.ndarray]:
        """(inputs (N, 1, S, S) float32, soft targets (N, K) float32), shuffled."""
        cfg, size = self.cfg, self.cfg.model.input_size
        if cfg.samples_per_epoch is None or cfg.augment is None:  # the paper: every fixed variant once
            items = [(dihedral(self.train.frames[i], d), R.one_hot(GESTURES[self.train.labels[i]]))
                     for i in range(len(self.train.labels)) for d in range(8)]
            items += [(none_frame(self.rng), R.one_hot("None")) for _ in range(int(len(items) * cfg.none_fraction))]
        else:
            n = cfg.samples_per_epoch
            n_none, n_rend = int(n * cfg.none_fraction), int(n * cfg.rendered_fraction)
            n_unk = int(n * cfg.unknown_fraction) if len(self.unknown) else 0
            kinds = (["none"] * n_none + ["rendered"] * n_rend + ["unknown"] * n_unk
                     + ["real"] * (n - n_none - n_rend - n_unk))
            items = [self.sample(k) for k in kinds]
        order = self.rng.permutation(len(items))
        x = np.concatenate([model_inputs([items[i][0] for i in order[j : j + 256]], size, self.pre)
                            for j in range(0, len(order), 256)])
        y = np.stack([items[i][1] for i in order]).astype(np.float32)
        return x, y


def _optimizer(cfg: TrainConfig, model: SqueezeNet) -> torch.optim.Optimizer:
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(model.parameters(), lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)
    return torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)


def training_sets(cfg: TrainConfig, data_dir, other_dir, log) -> list[PersonSet]:
    """The people of `cfg.people` that are on this machine, kojak (required) first."""
    if "kojak" not in cfg.people:
        raise ValueError("training needs the silhouettes (people must include 'kojak')")
    unknown = [n for n in cfg.people if n not in ("kojak",) + OTHER_SETS]
    if unknown:
        raise ValueError(f"unknown hand set(s) {', '.join(unknown)}; known: kojak, {', '.join(OTHER_SETS)}")
    sets = [kojak(data_dir, val_fraction=cfg.val_fraction, test_fraction=cfg.test_fraction,
                  block=cfg.block_frames, guard=cfg.guard_frames)]
    others = [n for n in cfg.people if n != "kojak"]
    if others:
        found = {ps.name: ps for ps in available_sets(data_dir, other_dir, names=None) if ps.name in others}
        missing = [n for n in others if n not in found]
        if missing:
            log(f"not on this machine, trained without: {', '.join(missing)} (other-hands; set {OTHER_ENV})")
        sets += [found[n] for n in others if n in found]
    return sets


def train(cfg: TrainConfig, *, data_dir: str | Path | None = None, out: str | Path | None = "weights",
          weights_name: str = "gesture_squeezenet.pt", manifest_name: str = "manifest.json",
          pre: PreprocessConfig = PreprocessConfig(), progress: bool = True, log=print,
          shift_suites: bool = True, other_dir: str | Path | None = None) -> dict:
    """Train with `cfg`; write `out/weights_name` and `out/manifest_name` (unless `out` is None).
    Returns the manifest dict. `shift_suites` adds the validation blocks through every shift suite
    to the manifest (a minute or two)."""
    t_start = time.perf_counter()
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(True)
    rng = np.random.default_rng(cfg.seed)
    sets = training_sets(cfg, data_dir, other_dir, log)
    split = sets[0].split  # kojak: the paper's subject, every class
    root = sets[0].root
    log(f"data {root}: train {len(split.train)}, val {len(split.val)}, test {len(split.test)} frames")
    loaded = {ps.name: {part: load_frames(getattr(ps.split, part), pre, person=i) for part in ("train", "val", "test")}
              for i, ps in enumerate(sets)}
    for ps in sets[1:]:
        log(f"{ps.name} {ps.root}: train {len(ps.split.train)}, val {len(ps.split.val)}, test {len(ps.split.test)} frames")
    train_d = concat([parts["train"] for parts in loaded.values()])
    val_d, test_d = loaded[sets[0].name]["val"], loaded[sets[0].name]["test"]
    rend_d = rendered_set(30, seed=cfg.seed + 1000)
    size = cfg.model.input_size
    model = build_model(cfg.model)
    opt = _optimizer(cfg, model)
    sampler = Sampler(cfg, train_d, rng, pre)
    first = sampler.epoch()
    steps_per_epoch = (len(first[0]) + cfg.batch_size - 1) // cfg.batch_size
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
            xs, ys = first if epoch == 0 else sampler.epoch()
            model.train()
            losses = []
            for b in range(0, len(xs), cfg.batch_size):
                x = torch.from_numpy(xs[b : b + cfg.batch_size])  # (B, 1, S, S)
                y = torch.from_numpy(ys[b : b + cfg.batch_size])  # (B, K) soft targets
                y = y * (1 - cfg.label_smoothing) + cfg.label_smoothing / K
                loss = -(y * F.log_softmax(model(x), dim=1)).sum(1).mean()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                if sched is not None:
                    sched.step()
                losses.append(loss.item())
                bar.update(task, advance=1, loss=float(np.mean(losses[-50:])))
            v = evaluate(model, val_d, size, pre)
            r = evaluate(model, rend_d, size, pre)
            history.append({"epoch": epoch + 1, "loss": float(np.mean(losses)), "val_accuracy": v["accuracy"],
                            "rendered_accuracy": r["accuracy"]})
            vs = f"{v['accuracy']:.3f}" if v["accuracy"] is not None else "-"
            bar.update(task, epoch=f"{epoch + 1}/{cfg.epochs}", val=f"{vs} rendered {r['accuracy']:.3f}")
            if not progress:
                log(f"epoch {epoch + 1}/{cfg.epochs} loss {np.mean(losses):.4f} val {vs} rendered {r['accuracy']:.3f}")
    train_seconds = time.perf_counter() - t_start

    result = {
        "format": "hsi-gesture-manifest/2",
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
            "people": {ps.name: {"dir": str(ps.root), "train_frames": len(ps.split.train), "val_frames": len(ps.split.val),
                                 "test_frames": len(ps.split.test)} for ps in sets},
            "generated": "frames without a hand (black, noise, blobs), real hands sliding out of view, rendered "
                         "hands of varied anatomy (hsi.vision.render.TRAIN_ANATOMY)",
        },
        "val": evaluate(model, val_d, size, pre),
        "test": evaluate(model, test_d, size, pre),
        "rendered": evaluate(model, rend_d, size, pre),
        "people": {name: {part: evaluate(model, parts[part], size, pre) for part in ("val", "test")}
                   for name, parts in loaded.items()},
        "history": history,
        "train_seconds": round(train_seconds, 1),
        "torch": torch.__version__,
        "python": platform.python_version(),
    }
    if shift_suites and split.val:
        from hsi.vision.training.shift import real_suites

        suites = real_suites(split.val, seed=cfg.seed + 99)
        result["val_shift"] = {s.name: evaluate(model, Data(s.frames, np.array([GESTURES.index(g) for g in s.labels])),
                                                size, pre)["accuracy"] for s in suites}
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
