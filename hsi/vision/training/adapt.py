"""`hsi adapt`: teach the classifier one person's hand in a minute, without forgetting the rest.

    frames = collect_folder("my_hand/")            # or collect_video(...), collect_camera(...)
    result = adapt(frames, out="my_hand.pt")      # writes my_hand.pt and my_hand.json

What it does, on one CPU thread:

1. Split the user's frames per class: the last `holdout` share of each class (in capture order,
   a contiguous run, so neighbouring video frames do not leak) is kept for judging. Frames
   labelled `None` (the user's own scene with no hand in view, or hands doing something else)
   are taught as "no command" like any class.
2. Build a training set: each remaining user frame `copies` times (as given, then through a light
   `augment.other_pipeline`: tilt, finger width, ragged edges, holes, low resolution; nothing that
   changes the person), plus a replay set of every class: real frames from the training blocks of
   every person on the machine (`hsi.vision.training.people`, unknown gestures included), rendered
   hands and frames without a hand.
3. Fine-tune the whole network (every layer: a new person's hand differs in its shapes, not only
   in its class boundaries) on batches that are half the user's frames and half replay, with a
   loss on the labels, the base model's own predictions on the replay (distillation) and a pull
   towards the base weights (L2-SP), so it learns the user without forgetting the rest; seeded.
4. Judge before and after on the held-out user frames (and on the dataset's test blocks when
   present), write the weights (same format, BatchNorm already folded, fp16) and a JSON manifest
   beside them (`FILE` with suffix `.json`).

Every command that takes `--weights`, and `HSI_WEIGHTS`, accepts the adapted file.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from hsi import GESTURES
from hsi.config import ConfigError
from hsi.vision import render as R
from hsi.vision.classifier import GestureClassifier
from hsi.vision.config import AugmentConfig
from hsi.vision.dataset import DatasetError, list_samples
from hsi.sources import label_of, read_image
from hsi.vision.preprocess import preprocess, reduce
from hsi.vision.weights import save_weights, sha256
from hsi.vision.training.augment import binary, none_frame, other_pipeline
from hsi.vision.training.framing import arm_down

HANDS = GESTURES[:-1]
K = len(GESTURES)


class AdaptError(ConfigError):
    """Bad input to `hsi adapt` (one line; the CLI exits 2)."""


@dataclass
class UserFrames:
    """The user's frames by label, in capture order, and where they came from."""

    by_label: dict[str, list[np.ndarray]]
    source: str
    saved: list[str] = field(default_factory=list)  # files written while capturing (no display)


@dataclass(frozen=True)
class AdaptConfig:
    max_per_class: int = 60  # frames kept per class (evenly spaced over the capture)
    holdout: float = 0.25  # share of each class kept for judging (the last frames)
    copies: int = 6  # training copies of each user frame (the first as given)
    replay_per_class: int = 30  # rendered replay frames per class (None: frames without a hand)
    replay_real_per_class: int = 30  # real replay frames per class and person, from their training blocks
    steps: int = 200
    batch_size: int = 64
    lr: float = 1e-3  # peak learning rate (one cycle)
    distill: float = 2.0  # weight of the base model's predictions on the replay
    l2sp: float = 1e-3  # pull towards the base weights
    seed: int = 0


# --- collecting frames --------------------------------------------------------------------------


def _check_labels(by_label: dict[str, list[np.ndarray]], source: str) -> dict[str, list[np.ndarray]]:
    by_label = {k: v for k, v in by_label.items() if v}
    if not by_label:
        raise AdaptError(f"{source}: no labelled frames (expected subfolders named C, Fist, L, Ok, Palm, Peace, None)")
    if set(by_label) == {"None"}:
        raise AdaptError(f"{source}: only None frames; give at least one hand gesture beside them")
    few = [f"{k} ({len(v)})" for k, v in by_label.items() if len(v) < 4]
    if few:
        raise AdaptError(f"{source}: too few frames for {', '.join(few)}; give at least 4 per gesture (about 40 is best)")
    return by_label


def collect_folder(root: str | Path) -> UserFrames:
    """A folder with one subfolder per label (or dataset-prefixed file names)."""
    try:
        samples = list_samples(root)
    except DatasetError as e:
        raise AdaptError(str(e)) from None
    by_label: dict[str, list[np.ndarray]] = {}
    for s in sorted(samples, key=lambda s: (s.label, s.frame, str(s.path))):
        try:
            by_label.setdefault(s.label, []).append(read_image(s.path))
        except ValueError:
            continue  # an unreadable file is skipped
    return UserFrames(_check_labels(by_label, str(root)), f"folder {root}")


def read_label_file(path: str | Path) -> list[tuple[float, float, str]]:
    """Lines `START_S END_S LABEL` (seconds from the video's start, END exclusive; `#` comments,
    blank lines ignored) -> [(start, end, label), ...]. `AdaptError` naming the line on bad input."""
    path = Path(path)
    if not path.is_file():
        raise AdaptError(f"label file not found: {path}")
    spans = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        try:
            start, end = float(parts[0]), float(parts[1])
        except (ValueError, IndexError):
            raise AdaptError(f"{path}:{n}: expected 'START_S END_S LABEL', got {line!r}") from None
        lab = label_of(parts[2]) if len(parts) == 3 else None
        if lab is None or end <= start:
            raise AdaptError(f"{path}:{n}: expected 'START_S END_S LABEL' with END > START and LABEL one of "
                             f"{', '.join(GESTURES)}; got {line!r}")
        spans.append((start, end, lab))
    if not spans:
        raise AdaptError(f"{path}: no labelled spans")
    return spans


def collect_video(video: str | Path, labels: str | Path) -> UserFrames:
    """A video and its label file (`read_label_file`); frames outside every span are ignored."""
    from hsi.sources import SourceError, open_source

    spans = read_label_file(labels)
    by_label: dict[str, list[np.ndarray]] = {}
    try:
        with open_source(f"video:{video}") as src:
            for fr in src:
                lab = next((g for a, b, g in spans if a <= fr.t < b), None)
                if lab is not None:
                    by_label.setdefault(lab, []).append(fr.image)
    except SourceError as e:
        raise AdaptError(str(e)) from None
    return UserFrames(_check_labels(by_label, str(video)), f"video {video} with labels {labels}")


def collect_camera(frames: Iterable, classes: Sequence[str], *, seconds: float = 3.0, countdown_s: float = 3.0,
                   show: Callable[[str, np.ndarray | None, str], None] | None = None,
                   save_dir: Path | None = None) -> UserFrames:
    """Interactive capture from a camera's frames (`Frame` objects with `.image` and `.t`, seconds on
    the camera's clock): for each class, "show G ... 3, 2, 1" for `countdown_s`, then `seconds` of
    frames. `show(prompt, silhouette or None, stage)` draws the progress (stage "countdown",
    "capture", "done"); `save_dir` keeps every captured frame's silhouette as PNG when no window can
    show it. Untested on real camera hardware here (none on this machine): tests inject frames."""
    import cv2

    from hsi.vision.preprocess import silhouette

    it = iter(frames)
    by_label: dict[str, list[np.ndarray]] = {}
    saved: list[str] = []
    for g in classes:
        t0 = None
        while True:  # countdown
            fr = next(it, None)
            if fr is None:
                raise AdaptError("the camera stopped delivering frames")
            t0 = fr.t if t0 is None else t0
            left = countdown_s - (fr.t - t0)
            if left <= 0:
                break
            if show:
                show(f"show {g} ... {int(np.ceil(left))}", silhouette(fr.image), "countdown")
        start = fr.t
        while fr is not None and fr.t - start < seconds:
            by_label.setdefault(g, []).append(fr.image)
            sil = silhouette(fr.image)
            if show:
                show(f"{g}: {len(by_label[g])} frames", sil, "capture")
            if save_dir is not None:
                save_dir.mkdir(parents=True, exist_ok=True)
                p = save_dir / f"{g}_{len(by_label[g]):03d}.png"
                cv2.imwrite(str(p), sil)
                saved.append(str(p))
            fr = next(it, None)
        if show:
            show(f"{g}: {len(by_label.get(g, []))} frames", None, "done")
    return UserFrames(_check_labels(by_label, "camera"), "camera", saved)


# --- fine-tuning ----------------------------------------------------------------------------------


def _subsample(frames: list[np.ndarray], n: int) -> list[np.ndarray]:
    if len(frames) <= n:
        return list(frames)
    return [frames[int(i)] for i in np.linspace(0, len(frames) - 1, n).round()]


def split_user(user: UserFrames, cfg: AdaptConfig) -> tuple[dict[str, list], dict[str, list]]:
    """(train, held-out) frames per label: the last `holdout` share of each class is held out."""
    train, held = {}, {}
    for g, frames in user.by_label.items():
        frames = _subsample(frames, cfg.max_per_class)
        n_held = max(1, int(round(len(frames) * cfg.holdout)))
        train[g], held[g] = frames[:-n_held], frames[-n_held:]
    return train, held


def _replay(cfg: AdaptConfig, rng: np.random.Generator, data_dir) -> tuple[list[np.ndarray], list[int], str]:
    """Replay frames of every class: real frames from the training blocks of every person on the
    machine (only the chosen files are read), rendered hands and frames without a hand."""
    frames, labels = [], []
    for i, g in enumerate(GESTURES):
        for _ in range(cfg.replay_per_class):
            frames.append(R.render_frame(g, rng, anatomy=R.TRAIN_ANATOMY.sample(rng)) if g != "None" else none_frame(rng))
            labels.append(i)
    what = f"{cfg.replay_per_class} rendered frames per class"
    if cfg.replay_real_per_class > 0:
        from hsi.vision.training.people import available_sets

        try:
            sets = available_sets(data_dir)
        except DatasetError:
            sets = []
        for ps in sets:  # every person alike, however many frames each has
            for g in GESTURES:
                cls = [s for s in ps.split.train if s.label == g]
                for j in rng.choice(len(cls), size=min(cfg.replay_real_per_class, len(cls)), replace=False) if cls else []:
                    frames.append(reduce(read_image(cls[int(j)].path)))
                    labels.append(GESTURES.index(g))
        what += (f" + {cfg.replay_real_per_class} per class and person from the training blocks of "
                 f"{', '.join(ps.name for ps in sets)}" if sets else " (no dataset found: no real replay)")
    return frames, labels, what


def _accuracy(clf: GestureClassifier, held: dict[str, list]) -> dict:
    """Raw (argmax) accuracy, and accepted accuracy and coverage under the reject rule."""
    frames = [f for g in held for f in held[g]]
    truth = [g for g in held for _ in held[g]]
    if not frames:
        return {"n": 0}
    preds = [p for i in range(0, len(frames), 64) for p in clf.predict_batch(frames[i : i + 64])]
    raw = float(np.mean([p.raw == t for p, t in zip(preds, truth)]))
    acc = [p.gesture == t for p, t in zip(preds, truth) if p.gesture != "None"]
    per = {g: float(np.mean([p.raw == g for p, t in zip(preds, truth) if t == g])) for g in held}
    return {"n": len(frames), "accuracy": raw, "per_class": per, "coverage": len(acc) / len(frames),
            "accepted_accuracy": float(np.mean(acc)) if acc else None}


def _subject_test(clf: GestureClassifier, data_dir) -> dict | None:
    """The dataset's test blocks (the training subject's unseen frames): raw accuracy, and the
    shares of frames without a command and with a wrong one; None without the dataset."""
    try:
        from hsi.vision.training.evaluate import evaluate_heldout

        r = evaluate_heldout(clf, data_dir, "test")
    except DatasetError:
        return None
    return {"n": r["n"], "accuracy": r["accuracy"], "abstained": r["abstained"], "command_wrong": r["command_wrong"]}


def adapt(user: UserFrames, *, out: str | Path, weights: str | Path | None = None, cfg: AdaptConfig = AdaptConfig(),
          data_dir=None, log=print, progress=None) -> dict:
    """Fine-tune the classifier at `weights` (default: $HSI_WEIGHTS or shipped) on `user`'s frames;
    write `out` and `out` with suffix `.json`. Returns the manifest. `progress(step, steps, loss)`
    is called during the fine-tuning."""
    t0 = time.perf_counter()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    base = GestureClassifier.load(weights)
    size, pre = base.input_size, base.preprocess_cfg
    train_f, held_f = split_user(user, cfg)
    before = _accuracy(base, held_f)
    subject_before = _subject_test(base, data_dir)

    # training set: user frames (as given + light augmentation) and replay of every class
    light = AugmentConfig(clean_p=0.0, tight_p=0.0, frame_p=0.0, camera_p=0.0, edge_p=0.0, wrist_cut_p=0.0,
                          rotate_deg=10.0, morph_p=0.3, ragged_p=0.3, holes_p=0.15, speckle_p=0.15, low_res_p=0.15,
                          texture_p=0.0)
    u_frames, u_labels = [], []
    for g, frames in train_f.items():
        for f in frames:
            u_frames.append(f)
            u_labels.append(GESTURES.index(g))
            for _ in range(cfg.copies - 1):
                u_frames.append(other_pipeline(arm_down(binary(preprocess_mask(f, pre))), rng, light))
                u_labels.append(GESTURES.index(g))
    r_frames, r_labels, replay_what = _replay(cfg, rng, data_dir)

    def inputs(frames: list[np.ndarray]) -> torch.Tensor:
        return torch.from_numpy(np.stack([preprocess(f, size, pre) for f in frames])[:, None])  # (N, 1, S, S)

    model = base.model
    xu, xr = inputs(u_frames), inputs(r_frames)
    yu, yr = torch.tensor(u_labels), torch.tensor(r_labels)
    with torch.no_grad():
        teacher = torch.softmax(model.eval()(xr), dim=1)  # the base model on the replay
    anchors = [p.detach().clone() for p in model.parameters()]
    params = list(model.parameters())
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=0.0)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=cfg.steps, pct_start=0.15)
    half = cfg.batch_size // 2
    gen = torch.Generator().manual_seed(cfg.seed)
    model.train()
    for step in range(cfg.steps):
        iu = torch.randint(len(xu), (half,), generator=gen)
        ir = torch.randint(len(xr), (cfg.batch_size - half,), generator=gen)
        logits = model(torch.cat([xu[iu], xr[ir]]))
        lu, lr_ = logits[:half], logits[half:]
        loss = F.cross_entropy(lu, yu[iu], label_smoothing=0.05) + F.cross_entropy(lr_, yr[ir], label_smoothing=0.05)
        loss = loss + cfg.distill * F.kl_div(F.log_softmax(lr_, dim=1), teacher[ir], reduction="batchmean")
        loss = loss + cfg.l2sp * sum(((p - a) ** 2).sum() for p, a in zip(params, anchors))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        if progress is not None:
            progress(step + 1, cfg.steps, float(loss.item()))
    model.eval()
    base.refresh()  # the classifier's frozen copy still holds the base weights
    tuned_seconds = time.perf_counter() - t0

    after = _accuracy(base, held_f)
    subject_after = _subject_test(base, data_dir)
    out = Path(out)
    base_path = base.path
    meta = {"adapted_from": str(base_path), "base_sha256": sha256(base_path),
            "classes": sorted(train_f), "frames_per_class": {g: len(v) for g, v in train_f.items()}}
    try:
        save_weights(model, out, pre, reject=base.reject, meta=meta)
    except OSError as e:
        raise AdaptError(f"cannot write {out}: {e.strerror or e}") from None
    manifest = {
        "format": "hsi-gesture-adapt/1",
        "weights": {"file": str(out), "sha256": sha256(out), "bytes": out.stat().st_size},
        "base_weights": {"file": str(base_path), "sha256": meta["base_sha256"]},
        "source": user.source,
        "frames_per_class": {g: {"train": len(train_f[g]), "held_out": len(held_f[g])} for g in train_f},
        "classes_not_given": [g for g in GESTURES if g not in train_f],
        "held_out_user_frames": {"before": before, "after": after},
        "subject_test_blocks": {"before": subject_before, "after": subject_after,
                                "accuracy_drop_points": None if subject_before is None or subject_after is None
                                else round(100 * (subject_before["accuracy"] - subject_after["accuracy"]), 2)},
        "replay": replay_what,
        "fine_tuned": f"the whole network, {cfg.steps} steps of {cfg.batch_size} (half user, half replay)",
        "config": cfg.__dict__,
        "seconds": round(time.perf_counter() - t0, 1),
        "fine_tune_seconds": round(tuned_seconds, 1),
        "torch_threads": torch.get_num_threads(),
        "saved_frames": user.saved[:5] + ([f"... {len(user.saved) - 5} more"] if len(user.saved) > 5 else []),
    }
    out.with_suffix(".json").write_text(json.dumps(manifest, indent=2) + "\n")
    return manifest


def preprocess_mask(frame: np.ndarray, pre) -> np.ndarray:
    """The binary mask the pipeline thresholds a user frame to (what augmentation starts from)."""
    from hsi.vision.preprocess import binarize_frame

    return binarize_frame(frame, pre)
