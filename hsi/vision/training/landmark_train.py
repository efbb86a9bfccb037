"""Training the landmark gesture model (`hsi.vision.landmarks.gesture_model`) on landmark caches,
its reject rule on held-out sets, and the scores a swarm cares about. Seeded; seconds on one CPU
thread.

    model = train_model(data, LandmarkTrainConfig())     # all sets; reject rule from leave-one-set-out
    model.save("weights/gesture_landmarks.npz")

1. Each epoch draws `copies` augmented versions of every training hand (`augment`: turned, bent,
   other bones, depth, jitter, a wrong handedness now and then), plus None hands made from them
   (`landmark_augment.transplant` and `between`), and reads their features.
2. A small MLP (`hidden` widths, ReLU, dropout) is fitted with AdamW and label smoothing in torch,
   then written out as numpy arrays: inference needs no torch.
3. The reject rule's thresholds (`choose_reject`) are chosen on out-of-fold predictions: each set
   predicted by a model trained on the others, so they are tuned on people the model never saw,
   and never on the set a figure is reported for (`leave_one_set_out` nests this).
"""

from __future__ import annotations

import time
from itertools import product
from pathlib import Path

import numpy as np
from pydantic import Field

from hsi import GESTURES
from hsi.vision.config import _Frozen
from hsi.vision.landmarks.features import canonical, features_from_canonical
from hsi.vision.landmarks.gesture_model import (GestureModel, LandmarkRejectConfig, commands, hand_probabilities,
                                                 predict_hands)
from hsi.vision.prediction import Prediction
from hsi.vision.training import landmark_augment as A
from hsi.vision.training.landmark_data import LandmarkData

NONE = GESTURES.index("None")


class LandmarkTrainConfig(_Frozen):
    """One training run of the landmark gesture model. Angles in degrees, lengths in palm sizes."""

    hidden: tuple[int, ...] = Field((32, 16), description="hidden layer widths of the MLP")
    epochs: int = Field(12, ge=1)
    batch_size: int = Field(256, ge=1)
    lr: float = Field(3e-3, gt=0, description="peak learning rate (one cycle)")
    weight_decay: float = Field(1e-3, ge=0)
    dropout: float = Field(0.1, ge=0, lt=1)
    label_smoothing: float = Field(0.05, ge=0, lt=1)
    copies: int = Field(5, ge=1, description="augmented draws of each training hand per epoch (one as it is)")
    turn_deg: float = Field(20.0, ge=0, description="the hand turned towards or away from the camera, up to")
    bend_deg: float = Field(5.0, ge=0, description="standard deviation of each joint's extra bend")
    bone_spread: float = Field(0.08, ge=0, lt=1, description="each finger's bones scaled by 1 +- this")
    depth: tuple[float, float] = Field((0.7, 1.3), description="range of the factor on the depth (z)")
    jitter_xy: float = Field(0.02, ge=0, description="standard deviation of the noise on x and y")
    jitter_z: float = Field(0.05, ge=0, description="standard deviation of the noise on z")
    wrong_mirror: float = Field(0.1, ge=0, le=1, description="share of hands mirrored with their handedness kept")
    transplant: float = Field(0.15, ge=0, description="synthetic None hands of other finger patterns per epoch, as a "
                              "share of the real draws")
    between: float = Field(0.05, ge=0, description="hands half-way between two gestures per epoch (label None), as a "
                           "share of the real draws")
    between_t: tuple[float, float] = Field((0.35, 0.65), description="how far along from one gesture to the other")
    wrong_cost: float = Field(10.0, gt=0, description="choosing the reject rule: a wrong command costs this many "
                              "photos without a command")
    seed: int = 0
    threads: int = Field(1, ge=1, description="torch threads")


# --- the scores that matter to a swarm -----------------------------------------------------------


def scores(preds: list[Prediction] | np.ndarray, labels: np.ndarray | list[str]) -> dict:
    """Commands against the truth: `right` (share of gesture photos commanding their gesture),
    `none_commanded` (share of None photos commanding anything), `wrong` (share of all photos
    commanding something other than their truth), `missed` (gesture photos without a command),
    counts, and `right` per gesture."""
    cmds = np.array([p.gesture if isinstance(p, Prediction) else p for p in preds])
    labels = np.asarray(labels)
    hand, none = labels != "None", labels == "None"
    wrong = (cmds != "None") & (cmds != labels)
    share = lambda m: float(m.mean()) if m.size else None  # noqa: E731
    return {"photos": int(len(labels)), "gesture_photos": int(hand.sum()), "none_photos": int(none.sum()),
            "right": share(cmds[hand] == labels[hand]), "missed": share(cmds[hand] == "None"),
            "none_commanded": share(cmds[none] != "None"), "wrong": share(wrong), "wrong_count": int(wrong.sum()),
            "per_class_right": {g: share(cmds[labels == g] == g) for g in GESTURES[:-1] if (labels == g).any()}}


# --- augmentation and the epoch's training set ----------------------------------------------------


def augment(c: np.ndarray, rng: np.random.Generator, cfg: LandmarkTrainConfig) -> np.ndarray:
    """Canonical hands -> one augmented draw of each (`landmark_augment`)."""
    c = A.turn(c, rng, cfg.turn_deg)
    c = A.bend(c, rng, cfg.bend_deg)
    c = A.bones(c, rng, cfg.bone_spread)
    c = A.depth(c, rng, *cfg.depth)
    c = A.jitter(c, rng, cfg.jitter_xy, cfg.jitter_z)
    return A.mirror(c, rng, cfg.wrong_mirror)


def _features(c: np.ndarray) -> np.ndarray:
    """Features of (augmented) canonical hands: normalised again, as turning moves the axis."""
    return features_from_canonical(canonical(c, np.ones(len(c))))


def epoch_set(c: np.ndarray, y: np.ndarray, letters: np.ndarray, groups: np.ndarray, rng: np.random.Generator,
              cfg: LandmarkTrainConfig) -> tuple[np.ndarray, np.ndarray]:
    """One epoch's (features, labels): every hand as it is, `copies - 1` augmented draws of it, and
    the synthetic None hands (augmented too)."""
    n_real = len(c) * cfg.copies
    synth = np.concatenate([A.transplant(c, letters, groups, rng, int(round(cfg.transplant * n_real))),
                            A.between(c, y, groups, rng, int(round(cfg.between * n_real)), cfg.between_t, NONE)])
    drawn = augment(np.concatenate([np.tile(c, (cfg.copies - 1, 1, 1)), synth]), rng, cfg)
    ys = np.concatenate([np.tile(y, cfg.copies), np.full(len(synth), NONE)])
    return _features(np.concatenate([c, drawn])), ys


# --- fitting ------------------------------------------------------------------------------------


def fit(data: LandmarkData, cfg: LandmarkTrainConfig = LandmarkTrainConfig(), *, init: GestureModel | None = None,
        repeat: np.ndarray | None = None) -> GestureModel:
    """The MLP fitted on the found hands of `data` (reject rule: the default; `train_model`
    chooses one). `init`: start from this model's weights and standardisation (`hsi adapt`), else
    from scratch; `repeat`: (N,) times each photo of `data` is drawn per epoch (default once)."""
    import torch
    from torch import nn

    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    reps = np.ones(len(data), np.int64) if repeat is None else np.asarray(repeat, np.int64)
    keep = np.repeat(np.flatnonzero(data.found), reps[data.found])
    d = data.where(keep)
    if len(d) == 0 or len(set(d.y.tolist())) < 2:
        raise ValueError("too few hands to train on (need found hands of at least two labels)")
    c = canonical(d.points.astype(np.float32), d.handedness)  # float32: twice as fast as float64, as exact as needed
    if init is None:
        x0 = features_from_canonical(c)
        mean, scale = x0.mean(0), x0.std(0) + 1e-3
        widths = (x0.shape[1], *cfg.hidden, len(GESTURES))
    else:
        mean, scale = init.mean, init.scale
        widths = (init.layers[0][0].shape[0], *(len(b) for _, b in init.layers))
    layers: list[nn.Module] = []
    for a, b in zip(widths[:-2], widths[1:-1]):
        layers += [nn.Linear(a, b), nn.ReLU(), nn.Dropout(cfg.dropout)]
    net = nn.Sequential(*layers, nn.Linear(widths[-2], widths[-1]))
    linear = [m for m in net if isinstance(m, nn.Linear)]
    if init is not None:
        with torch.no_grad():
            for m, (w, b) in zip(linear, init.layers):
                m.weight.copy_(torch.from_numpy(w.T))
                m.bias.copy_(torch.from_numpy(b))
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    per_epoch = int(np.ceil(len(c) * cfg.copies * (1 + cfg.transplant + cfg.between) / cfg.batch_size)) + 1
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=cfg.lr, total_steps=cfg.epochs * per_epoch,
                                                pct_start=0.2)
    loss_fn = nn.CrossEntropyLoss(label_smoothing=cfg.label_smoothing)
    m_t, s_t = torch.from_numpy(mean), torch.from_numpy(scale)
    net.train()
    for _ in range(cfg.epochs):
        x, y = epoch_set(c, d.y, d.letter, d.set, rng, cfg)
        xt, yt = (torch.from_numpy(x) - m_t) / s_t, torch.from_numpy(y)
        for idx in torch.randperm(len(yt)).split(cfg.batch_size)[:per_epoch]:
            opt.zero_grad()
            loss_fn(net(xt[idx]), yt[idx]).backward()
            opt.step()
            sched.step()
    weights = tuple((m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()) for m in linear)
    return GestureModel(mean, scale, weights)


# --- the reject rule ----------------------------------------------------------------------------

_PRESENCE = (0.0, 0.3, 0.5, 0.7, 0.9)
_CONFIDENCE = tuple(float(x) for x in np.round(np.arange(0.3, 0.96, 0.05), 2))
_MARGIN = tuple(float(x) for x in np.round(np.arange(0.0, 0.61, 0.05), 2))


def choose_reject(data: LandmarkData, probs: np.ndarray, cfg: LandmarkTrainConfig) -> tuple[LandmarkRejectConfig, dict]:
    """The thresholds that cost least on `data`, whose (N, 7) `probs` come from models that never
    saw the photo (rows of unfound photos are ignored): a gesture photo without a command costs
    1, a wrong command `wrong_cost`; ties go to the lowest thresholds. Returns the rule and its
    scores there."""
    labels = np.array(GESTURES)[data.y]
    best = None
    for pres, conf, marg in product(_PRESENCE, _CONFIDENCE, _MARGIN):
        rule = LandmarkRejectConfig(min_presence=pres, min_confidence=conf, min_margin=marg)
        s = scores(np.array(GESTURES)[commands(probs, data.presence, data.found, rule)], labels)
        cost = s["missed"] * s["gesture_photos"] + cfg.wrong_cost * s["wrong_count"]
        if best is None or cost < best[0] - 1e-9:
            best = (cost, rule, s)
    return best[1], best[2]


def probabilities(model: GestureModel, data: LandmarkData) -> np.ndarray:
    """(N, 7) probabilities of every photo of `data` (rows of unfound photos: zeros)."""
    return hand_probabilities(model, data.points, data.handedness, data.found)


def out_of_fold(data: LandmarkData, cfg: LandmarkTrainConfig) -> np.ndarray:
    """(N, 7) probabilities, each set's photos from a model trained on the other sets."""
    out = np.zeros((len(data), len(GESTURES)), np.float32)
    for s in data.sets:
        held = data.set == s
        model = fit(data.where(~held), cfg)
        out[held] = probabilities(model, data.where(held))
    return out


def train_model(data: LandmarkData, cfg: LandmarkTrainConfig = LandmarkTrainConfig(), *,
                replay: bool = True, provenance: dict | None = None) -> GestureModel:
    """The model on every set of `data`, its reject rule chosen on leave-one-set-out predictions
    (with a single set: the default rule). `replay`: keep the training hands in the model for
    `hsi adapt`."""
    t0 = time.perf_counter()
    model = fit(data, cfg)
    reject, oof = LandmarkRejectConfig(), None
    if len(data.sets) >= 2:
        reject, oof = choose_reject(data, out_of_fold(data, cfg), cfg)
    found = data.where(data.found)
    rep = {}
    if replay:
        rep = {"replay_points": canonical(found.points, found.handedness).astype(np.float16),
               "replay_handedness": np.ones(len(found), np.float16),
               "replay_labels": found.y.astype(np.int8), "replay_sets": found.set.astype("U32"),
               "replay_letters": found.letter.astype("U8"),
               "replay_names": np.array(["/".join(Path(p).parts[-3:]) for p in found.path], dtype="U64")}
    meta = {"training": {**(provenance or {}), "sets": list(data.sets), "photos": int(len(data)),
                         "hands_found": int(data.found.sum()), "config": cfg.model_dump(),
                         "reject_chosen_on": "leave-one-set-out predictions of the training sets" if oof else "default",
                         "out_of_fold_scores": oof, "seconds": round(time.perf_counter() - t0, 2)}}
    return GestureModel(model.mean, model.scale, model.layers, reject, meta, rep)


def predict_data(model: GestureModel, data: LandmarkData) -> list[Prediction]:
    """Every photo of `data` through the model and its reject rule (unfound photos: no_hand)."""
    return predict_hands(model, data.points, data.handedness, data.presence, data.found)


def report(preds: list[Prediction], data: LandmarkData) -> dict:
    """`scores` of every photo, per set and per letter (each letter's share commanding its
    label, or for a None letter commanding anything), the confusion matrices of the commands and
    of the model's own labels (rows truth, columns in `hsi.GESTURES` order), the share of photos
    with a hand found, and the count of each reject reason."""
    from collections import Counter

    from hsi.vision.training.metrics import confusion

    labels = data.labels
    cmds = np.array([p.gesture for p in preds])
    raw = np.array([p.raw for p in preds])
    per_letter = {}
    for x in sorted(set(data.letter.tolist())):
        m = data.letter == x
        ok = cmds[m] != "None" if labels[m][0] == "None" else cmds[m] == labels[m]
        per_letter[x] = {"label": str(labels[m][0]), "photos": int(m.sum()),
                         ("commanded" if labels[m][0] == "None" else "right"): float(ok.mean())}
    return {"all": scores(cmds, labels), "per_set": {s: scores(cmds[data.set == s], labels[data.set == s])
                                                      for s in data.sets},
            "per_letter": per_letter, "confusion": confusion(labels, cmds).tolist(),
            "confusion_raw": confusion(labels, raw).tolist(), "hands_found": float(data.found.mean()),
            "reasons": dict(Counter(str(p.reason) for p in preds))}
