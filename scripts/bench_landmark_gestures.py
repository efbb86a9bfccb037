"""Landmark gestures on colour photos, leave one set out: per set, per class, confusion, adapt, time.

    python scripts/bench_landmark_gestures.py [--data DIR] [--landmarks CACHE] [--json-out FILE]
                                              [--pipeline-photos 56] [--no-adapt]

The photos are ../shared/datasets/rgb-hands (4 sets, one person or capture each, 7 labels x 40
photos). Each photo went through the whole landmark pipeline, given whole to the palm detector
(no tracking): the landmark cache (`--landmarks`, made once with the shipped landmarker when
missing). A photo where no hand was found counts as missed (or, for a None photo, as no command).

1. **Leave one set out**: for each set, a model trained on the other three (`train_model`: its
   reject rule chosen on leave-one-set-out predictions *within those three*, so the held-out set
   chooses nothing), then every photo of the held-out set: gesture photos read right (%), None
   photos commanded (%), wrong commands (% of all photos), per set, per class, per letter, and
   the confusion matrix of the commands (rows truth).
2. **Unseen shapes**: for each None letter and each set, a model trained on the other three
   sets *without that letter* (with the fold's reject rule), then that letter's photos of the
   held-out set: how often a hand shape no training photo showed commands something, with and
   without the synthetic None hands (`transplant`, `between`).
3. **Adapt** (`hsi adapt --recognizer landmarks`): the fold's model adapted on the first half of
   each letter's photos of the held-out set in capture order (20 per label), judged on the rest
   of that set and on the three others, before and after, and the seconds it took (one thread).
4. **Time**, one thread, medians: the classifier alone (features, MLP, rule) on one hand, and the
   whole pipeline (`LandmarkRecognizer.predict_batch` on one photo: detector, landmarks,
   classifier) on `--pipeline-photos` photos spread over the sets, with the shipped model; its
   answers are checked against the cache (the same landmarks within a small tolerance).

Prints tables and writes JSON (default runs/bench_landmark_gestures.json). Timings on a shared
machine are noisy: medians, and the load average is recorded.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsi import GESTURES  # noqa: E402
from hsi.vision.landmarks.gesture_model import NONE  # noqa: E402
from hsi.sources import read_image  # noqa: E402
from hsi.vision.training.landmark_adapt import LandmarkAdaptConfig, adapt_model, first_half  # noqa: E402
from hsi.vision.training.landmark_data import LandmarkData, find_rgb_hands, load_or_build  # noqa: E402
from hsi.vision.training.landmark_train import LandmarkTrainConfig, predict_data, report, scores, train_model  # noqa: E402
from hsi.vision.training.metrics import format_confusion  # noqa: E402
from tables import table as _table, write_json  # noqa: E402  (scripts/tables.py)


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f}"


def leave_one_set_out(data: LandmarkData, cfg: LandmarkTrainConfig) -> tuple[dict, list, dict]:
    """(fold models by held-out set, every photo's prediction by the model that never saw its set,
    each fold's reject rule and training seconds)."""
    models, preds, folds = {}, [None] * len(data), {}
    for s in data.sets:
        held = data.set == s
        t0 = time.perf_counter()
        models[s] = train_model(data.where(~held), cfg)
        folds[s] = {"reject": models[s].reject.model_dump(), "train_seconds": round(time.perf_counter() - t0, 2)}
        for i, p in zip(np.flatnonzero(held), predict_data(models[s], data.where(held))):
            preds[i] = p
    return models, preds, folds


def unseen_shapes(data: LandmarkData, models: dict, cfg: LandmarkTrainConfig) -> dict:
    """{variant: {letter: share commanded}} for None letters no training photo showed (see 2.)."""
    from hsi.vision.landmarks.gesture_model import commands
    from hsi.vision.training.landmark_train import fit, probabilities

    variants = {"with synthetic None": cfg, "without": cfg.model_copy(update={"transplant": 0.0, "between": 0.0})}
    out = {}
    for name, vcfg in variants.items():
        out[name] = {}
        for x in sorted({x for x, y in zip(data.letter, data.y) if GESTURES[y] == "None"}):
            n = cmd = 0
            for s, fold in models.items():
                test = data.where((data.set == s) & (data.letter == x))
                model = fit(data.where((data.set != s) & (data.letter != x)), vcfg)
                cmd += int((commands(probabilities(model, test), test.presence, test.found, fold.reject) != NONE).sum())
                n += len(test)
            out[name][x] = {"photos": n, "commanded": cmd / n}
    return out


def adapt_bench(data: LandmarkData, models: dict, cfg: LandmarkAdaptConfig) -> dict:
    out = {}
    for s, base in models.items():
        held = data.where(data.set == s)
        others = data.where(data.set != s)
        first = first_half(held)
        t0 = time.perf_counter()
        tuned = adapt_model(base, held.where(first), cfg)
        secs = time.perf_counter() - t0
        rest = held.where(~first)
        out[s] = {"adapt_photos": int(first.sum()), "seconds": round(secs, 2),
                  "rest_before": scores(predict_data(base, rest), rest.labels),
                  "rest_after": scores(predict_data(tuned, rest), rest.labels),
                  "others_before": scores(predict_data(base, others), others.labels),
                  "others_after": scores(predict_data(tuned, others), others.labels)}
    return out


def timing(model_path: Path | None, data: LandmarkData, root: Path, n_photos: int, repeats: int = 300) -> dict:
    """ms per hand (classifier alone) and per photo (whole pipeline), one thread, medians; and
    how the pipeline's landmarks now compare with the cache's."""
    from hsi.vision.landmarks.gesture_model import predict_hands
    from hsi.vision.landmarks.recognizer import load_recognizer

    rec = load_recognizer(model_path, threads=1, tracking=False)
    found = np.flatnonzero(data.found)
    one = [(data.points[i:i + 1], data.handedness[i:i + 1], data.presence[i:i + 1], data.found[i:i + 1])
           for i in found[:50]]
    clf_ms = []
    for k in range(repeats):
        t0 = time.perf_counter()
        predict_hands(rec.model, *one[k % len(one)])
        clf_ms.append(1000 * (time.perf_counter() - t0))
    pick = np.linspace(0, len(data) - 1, min(n_photos, len(data))).round().astype(int)
    pipe_ms, same_found, max_dev = [], 0, 0.0
    for i in pick:
        img = read_image(root / data.path[i] if not Path(data.path[i]).is_absolute() else data.path[i])
        t0 = time.perf_counter()
        rec.predict_batch([img])
        pipe_ms.append(1000 * (time.perf_counter() - t0))
        hand = rec.last_hand
        same_found += (hand is not None) == bool(data.found[i])
        if hand is not None and data.found[i]:
            max_dev = max(max_dev, float(np.abs(hand.points[:, :2] - data.points[i, :, :2]).max()))
    return {"classifier_ms_median": round(float(np.median(clf_ms)), 3),
            "pipeline_ms_median": round(float(np.median(pipe_ms)), 1),
            "pipeline_ms_p90": round(float(np.percentile(pipe_ms, 90)), 1), "pipeline_photos": int(len(pick)),
            "pipeline_agrees_with_cache": {"found_same": f"{same_found}/{len(pick)}", "max_xy_px": round(max_dev, 3)},
            "model": str(rec.path), "parameters": rec.model.parameters,
            "model_file_kb": round(os.path.getsize(rec.path) / 1024, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None, help="colour photos (default ../shared/datasets/rgb-hands)")
    ap.add_argument("--landmarks", type=Path, default=None, help="their landmark cache (made when missing)")
    ap.add_argument("--model", type=Path, default=None, help="model to time (default: the shipped one)")
    ap.add_argument("--json-out", type=Path, default=ROOT / "runs" / "bench_landmark_gestures.json")
    ap.add_argument("--pipeline-photos", type=int, default=56, help="photos timed through the whole pipeline")
    ap.add_argument("--no-adapt", action="store_true", help="skip the adapt figures")
    ap.add_argument("--no-unseen", action="store_true", help="skip the unseen-shape figures (32 trainings)")
    a = ap.parse_args(argv)
    root = find_rgb_hands(a.data)
    data, cache = load_or_build(root, a.landmarks, log=print)
    cfg = LandmarkTrainConfig()
    result: dict = {"data": str(root), "landmark_cache": str(cache), "photos": len(data),
                    "hands_found": float(data.found.mean()), "config": cfg.model_dump(),
                    "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                    "load_average": os.getloadavg()[0]}

    models, preds, folds = leave_one_set_out(data, cfg)
    r = report(preds, data)
    result["leave_one_set_out"] = {**r, "folds": folds}
    _table("Leave one set out: each set judged by a model trained on the other three (whole pipeline, each photo "
           "given whole)", ["held-out set", "photos", "hand found %", "gestures right %", "None commanded %",
                            "wrong commands % (of all)", "reject rule (presence, confidence, margin)"],
           [[s, v["photos"], _pct(float(data.found[data.set == s].mean())), _pct(v["right"]), _pct(v["none_commanded"]),
             f"{_pct(v['wrong'])} ({v['wrong_count']})",
             "{min_presence}, {min_confidence}, {min_margin}".format(**folds[s]["reject"])]
            for s, v in r["per_set"].items()]
           + [["all", r["all"]["photos"], _pct(r["hands_found"]), _pct(r["all"]["right"]),
               _pct(r["all"]["none_commanded"]), f"{_pct(r['all']['wrong'])} ({r['all']['wrong_count']})", ""]])
    labels = data.labels
    cmds = np.array([p.gesture for p in preds])
    rows = []
    for g in GESTURES:
        m = labels == g
        found = _pct(float(data.found[m].mean()))
        if g == "None":
            rows.append([g, int(m.sum()), found, "-", _pct(float((cmds[m] != "None").mean())), "-"])
        else:
            rows.append([g, int(m.sum()), found, _pct(float((cmds[m] == g).mean())), "-",
                         _pct(float(((cmds[m] != "None") & (cmds[m] != g)).mean()))])
    _table("Leave one set out, per class (the four held-out sets together)",
           ["class", "photos", "hand found %", "right %", "commanded %", "wrong %"], rows)
    _table("Leave one set out, per letter", ["letter", "label", "photos", "right % / commanded % (None)"],
           [[x, v["label"], v["photos"], _pct(v.get("right", v.get("commanded")))] for x, v in r["per_letter"].items()])
    print("\nconfusion of the commands, leave one set out (rows truth, columns commanded):")
    print(format_confusion(np.array(r["confusion"])))
    print("\nreject reasons:", r["reasons"])

    if not a.no_unseen:
        un = unseen_shapes(data, models, cfg)
        result["unseen_shapes"] = un
        letters = list(next(iter(un.values())))
        _table("Unseen shapes: a None letter left out of training (and its set held out), its photos commanded %",
               ["training", *letters], [[v, *(_pct(un[v][x]["commanded"]) for x in letters)] for v in un])

    if not a.no_adapt:
        acfg = LandmarkAdaptConfig()
        ad = adapt_bench(data, models, acfg)
        result["adapt"] = {"config": acfg.model_dump(), "per_set": ad}
        _table("Adapt on 20 photos per label of the held-out set (its first half per letter), judged on the rest "
               "of it and on the other three sets", ["set", "seconds", "rest right % before -> after",
                                                    "rest None commanded % before -> after",
                                                    "rest wrong % before -> after", "others right % before -> after",
                                                    "others wrong % before -> after"],
               [[s, v["seconds"], f"{_pct(v['rest_before']['right'])} -> {_pct(v['rest_after']['right'])}",
                 f"{_pct(v['rest_before']['none_commanded'])} -> {_pct(v['rest_after']['none_commanded'])}",
                 f"{_pct(v['rest_before']['wrong'])} -> {_pct(v['rest_after']['wrong'])}",
                 f"{_pct(v['others_before']['right'])} -> {_pct(v['others_after']['right'])}",
                 f"{_pct(v['others_before']['wrong'])} -> {_pct(v['others_after']['wrong'])}"] for s, v in ad.items()])

    try:
        t = timing(a.model, data, root, a.pipeline_photos)
    except ValueError as e:  # no model file to time (train one first)
        print(f"\ntiming skipped: {e}")
    else:
        result["time"] = t
        _table("Time, one thread (medians)", ["what", "ms"],
               [["classifier alone (features + MLP + rule, one hand)", t["classifier_ms_median"]],
                [f"whole pipeline, one photo ({t['pipeline_photos']} photos; p90 {t['pipeline_ms_p90']})",
                 t["pipeline_ms_median"]]])
        print(f"pipeline vs cache: {t['pipeline_agrees_with_cache']}; model {t['model']}: {t['parameters']} "
              f"parameters, {t['model_file_kb']} kB")
    write_json(a.json_out, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
