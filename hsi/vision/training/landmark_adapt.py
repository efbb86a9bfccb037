"""`hsi adapt --recognizer landmarks`: teach the landmark gesture model one person's hand from
about 20 frames per gesture, in seconds on one thread, without forgetting everyone else.

    user = user_hands(frames_by_label, landmarker)     # their frames -> LandmarkData (set "user")
    model = adapt_model(base, user)                    # fine-tuned GestureModel

The base model's file carries its training hands (`replay_*` arrays); fine-tuning starts from
the base weights and draws, each epoch, the user's hands (about `user_share` of the draws) and
every replayed hand, all augmented as in training (`landmark_train.epoch_set`), None hands made
from the user's own fingers included. The standardisation and the reject rule stay the base's;
the adapted file replays the base's hands and the user's (adapting it again keeps both).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from pydantic import Field

from hsi import GESTURES
from hsi.vision.config import _Frozen
from hsi.vision.landmarks.features import canonical
from hsi.vision.landmarks.gesture_model import GestureModel
from hsi.vision.landmarks.recognizer import hands_arrays
from hsi.vision.training.landmark_data import LandmarkData
from hsi.vision.training.landmark_train import LandmarkTrainConfig, fit, predict_data, scores

USER = "user"


class LandmarkAdaptConfig(_Frozen):
    """Fine-tuning on a new person's hands."""

    epochs: int = Field(12, ge=1)
    copies: int = Field(4, ge=1, description="augmented draws of each hand per epoch (one as it is)")
    lr: float = Field(1e-3, gt=0, description="peak learning rate (one cycle), a third of training's")
    user_share: float = Field(0.5, gt=0, lt=1, description="share of each epoch's draws that are the user's hands")
    holdout: float = Field(0.25, ge=0, lt=1, description="`adapt`: the last share of each label's frames (capture "
                           "order) kept to judge before and after")
    seed: int = 0
    threads: int = Field(1, ge=1, description="torch threads")


def user_hands(by_label: dict[str, list[np.ndarray]], landmarker) -> LandmarkData:
    """A person's frames by label -> their hands (each frame given whole to the landmarker)."""
    hands, labels = [], []
    for g, frames in by_label.items():
        for f in frames:
            landmarker.reset()
            hands.append(landmarker.find(f))
            labels.append(g)
    points, handedness, presence, found = hands_arrays(hands)
    n = len(labels)
    return LandmarkData(np.array([""] * n), np.array([USER] * n), np.array(labels),
                        np.array([GESTURES.index(g) for g in labels], np.int64), found, points, presence, handedness)


def replay_data(model: GestureModel) -> LandmarkData:
    """The training hands a model file carries (canonical landmarks), as LandmarkData."""
    r = model.replay
    if "replay_points" not in r:
        raise ValueError(f"{model.path}: this model carries no training hands to replay; adapt the shipped model "
                         "or one trained with `hsi train --recognizer landmarks`")
    n = len(r["replay_labels"])
    return LandmarkData(r["replay_names"].astype(str), r["replay_sets"].astype(str), r["replay_letters"].astype(str),
                        r["replay_labels"].astype(np.int64), np.ones(n, bool), r["replay_points"].astype(np.float32),
                        np.ones(n, np.float32), r["replay_handedness"].astype(np.float32))


def _concat(a: LandmarkData, b: LandmarkData) -> LandmarkData:
    from dataclasses import fields

    return LandmarkData(**{f.name: np.concatenate([getattr(a, f.name), getattr(b, f.name)]) for f in fields(a)})


def adapt_model(base: GestureModel, user: LandmarkData, cfg: LandmarkAdaptConfig = LandmarkAdaptConfig()) -> GestureModel:
    """`base` fine-tuned on `user`'s found hands with the base's replay (see the module docstring)."""
    replay = replay_data(base)
    n_user = int(user.found.sum())
    if n_user == 0:
        raise ValueError("no hand was found in any of the frames to adapt on")
    k = max(1, int(round(cfg.user_share / (1 - cfg.user_share) * len(replay) / n_user)))
    data = _concat(replay, user)
    repeat = np.concatenate([np.ones(len(replay), np.int64), np.full(len(user), k)])
    train_cfg = LandmarkTrainConfig(**{**base.meta.get("training", {}).get("config", {}), "epochs": cfg.epochs,
                                       "copies": cfg.copies, "lr": cfg.lr, "seed": cfg.seed, "threads": cfg.threads})
    tuned = fit(data, train_cfg, init=base, repeat=repeat)
    found = user.where(user.found)
    rep = {"replay_points": np.concatenate([base.replay["replay_points"],
                                            canonical(found.points, found.handedness).astype(np.float16)]),
           "replay_handedness": np.ones(len(replay) + len(found), np.float16),
           "replay_labels": np.concatenate([base.replay["replay_labels"], found.y.astype(np.int8)]),
           "replay_sets": np.concatenate([base.replay["replay_sets"], found.set.astype("U32")]),
           "replay_letters": np.concatenate([base.replay["replay_letters"], found.letter.astype("U8")]),
           "replay_names": np.concatenate([base.replay["replay_names"],
                                           np.array([f"{USER}/{x}/{i}" for i, x in enumerate(found.letter)], "U64")])}
    meta = {**base.meta, "adapted": {"base": str(base.path) if base.path else None, "user_hands": n_user,
                                     "user_frames": int(len(user)), "config": cfg.model_dump()}}
    return GestureModel(tuned.mean, tuned.scale, tuned.layers, base.reject, meta, rep)


def split_user(user: LandmarkData, holdout: float) -> tuple[LandmarkData, LandmarkData]:
    """(adapt on, held out): the last `holdout` share of each label's frames, in capture order."""
    held = np.zeros(len(user), bool)
    for g in np.unique(user.y):
        idx = np.flatnonzero(user.y == g)
        n = int(round(len(idx) * holdout))
        if n:
            held[idx[-n:]] = True
    return user.where(~held), user.where(held)


def first_half(data: LandmarkData) -> np.ndarray:
    """Mask of the first half of each letter's photos in capture order (the file's frame number),
    the rest held out: how the benchmark adapts on one person and judges on their other photos."""
    from hsi.sources import frame_number

    number = np.array([frame_number(Path(p)) or 0 for p in data.path])
    mask = np.zeros(len(data), bool)
    for x in np.unique(data.letter):
        idx = np.flatnonzero(data.letter == x)
        idx = idx[np.argsort(number[idx], kind="stable")]
        mask[idx[: len(idx) // 2]] = True
    return mask


def adapt(by_label: dict[str, list[np.ndarray]], *, out: str | Path, base_path: str | Path | None = None,
          landmarker=None, cfg: LandmarkAdaptConfig = LandmarkAdaptConfig()) -> dict:
    """The whole command: landmarks of the frames, the hold-out split, fine-tuning, the file
    `out` and its manifest `out` with suffix `.json` (returned): scores before and after on the
    held-out frames."""
    from hsi.vision.landmarks import load_landmarker

    t0 = time.perf_counter()
    base = GestureModel.load(base_path)
    user = user_hands(by_label, landmarker or load_landmarker(threads=1, tracking=False))
    train, held = split_user(user, cfg.holdout)
    model = adapt_model(base, train, cfg)
    seconds = time.perf_counter() - t0
    out = Path(out)
    model.save(out)
    manifest = {"weights": str(out), "base": str(base.path), "seconds": round(seconds, 2),
                "frames": {g: len(v) for g, v in by_label.items()}, "hands_found": int(user.found.sum()),
                "adapted_on": int(len(train)), "held_out": int(len(held)), "config": cfg.model_dump(),
                "held_out_before": scores(predict_data(base, held), held.labels) if len(held) else None,
                "held_out_after": scores(predict_data(model, held), held.labels) if len(held) else None}
    out.with_suffix(".json").write_text(json.dumps(manifest, indent=2))
    return manifest
