"""Recognition judged as a swarm feels it: per person, per class, per event, and `hsi adapt`.

    python scripts/bench_recognition.py [--weights FILE] [--sections frames,framing,video,adapt,speed]
                                        [--json-out FILE] [--quick]

Every figure is on frames the model was not trained on: the training subject's (`kojak`) test
blocks, and the held-out blocks of the other people on this machine (`emojinator`, `stes`; see
`hsi.vision.training.people`). Sections:

- `frames`: per set, each held-out frame as captured and as a webcam would frame it
  (`hsi.vision.training.framing`): share of hand frames commanded right / abstained / wrong,
  per class, and the share of unknown-gesture frames (`None` folders) that command anything.
- `framing`: the framings of issue 16 one by one on every set's hand frames: tilted 0/25/45
  degrees, the arm off the frame or ending at a sleeve, the hand a fifth / half / all of the frame.
- `video`: webcam videos (640x480, 30 frames/s, mp4 round trip, holds 0.8..1.5 s, gaps 0.3..0.6 s
  and direct switches) of every ordered pair of a set's gestures and three longer chains, through
  the classifier and the temporal filter: missed, wrong and extra events, latency.
- `adapt`: `hsi adapt` with 40 frames per gesture (and 40 None frames) of a person the base model
  never saw, judged on that person's held-out blocks and on kojak's test blocks, before and after.
  The base is a model trained without that person (`--adapt-base NAME=FILE`, default: the
  kojak-only model in weights/comparison/ for every other person).
- `speed`: latency per 640x480 frame on one thread (preprocessing, whole predict), weights size.

Prints tables and writes JSON (default runs/vision/recognition.json).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsi.sources import read_image  # noqa: E402
from hsi.vision.classifier import GestureClassifier  # noqa: E402
from hsi.vision.preprocess import analyse  # noqa: E402
from hsi.vision.training.evaluate import commands  # noqa: E402
from hsi.vision.training.framing import Placement, binary, place, random_placement  # noqa: E402
from hsi.vision.training.people import PersonSet, available_sets  # noqa: E402
from hsi.vision.config import FilterConfig  # noqa: E402
from hsi.vision.training.webcam import judge_videos, person_videos  # noqa: E402
from tables import table as _table  # noqa: E402  (scripts/tables.py)

KOJAK_ONLY = ROOT / "weights" / "comparison" / "kojak_only.pt"


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _sample(samples, n: int, rng: np.random.Generator):
    idx = rng.choice(len(samples), min(n, len(samples)), replace=False)
    return [samples[int(i)] for i in sorted(idx)]


def section_frames(clf: GestureClassifier, sets: list[PersonSet], n: int) -> dict:
    rng = np.random.default_rng(0)
    out, rows = {}, []
    for ps in sets:
        samples = _sample(ps.split.test, n, rng)
        masks = [read_image(s.path) for s in samples]
        labels = [s.label for s in samples]
        res = {"captured": commands(clf, masks, labels),
               "webcam": commands(clf, [place(binary(m), random_placement(rng, max_angle=30)) for m in masks], labels)}
        out[ps.name] = res
        for how, r in res.items():
            rows.append([ps.name, how, r["hand_frames"], _pct(r["right"]), _pct(r["abstained"]), _pct(r["wrong"]),
                         r["unknown_frames"], _pct(r["unknown_wrong"]),
                         " ".join(f"{g}:{_pct(v)}" for g, v in r["per_class_right"].items())])
    _table("held-out frames: commands per frame (%)", ["set", "framing", "hand", "right", "abstain", "wrong",
                                                       "unknown", "unk->cmd", "right per class"], rows)
    return out


FRAMINGS = {
    "upright, arm off the frame": dict(angle=0.0, sleeve=None, height=0.6),
    "tilted 25 deg": dict(angle=25.0, sleeve=None, height=0.6),
    "tilted 45 deg": dict(angle=45.0, sleeve=None, height=0.6),
    "sleeve mid-frame": dict(angle=0.0, sleeve=0.6, height=0.6),
    "sleeve + tilted 30 deg": dict(angle=30.0, sleeve=0.8, height=0.6),
    "a fifth of the frame": dict(angle=0.0, sleeve=None, height=0.2),
    "all of the frame": dict(angle=0.0, sleeve=None, height=0.95),
}


def section_framing(clf: GestureClassifier, sets: list[PersonSet], n: int) -> dict:
    rng = np.random.default_rng(1)
    out, rows = {}, []
    for name, f in FRAMINGS.items():
        out[name] = {}
        row = [name]
        for ps in sets:
            samples = _sample([s for s in ps.split.test if s.label != "None"], n, rng)
            frames = []
            for s in samples:
                sign = 1 if rng.random() < 0.5 else -1
                cy = 0.5 if f["height"] > 0.9 else float(rng.uniform(0.35, 0.6))
                p = Placement(f["height"], float(rng.uniform(0.3, 0.7)), cy, sign * f["angle"], f["sleeve"],
                              bool(rng.random() < 0.5))
                frames.append(place(binary(read_image(s.path)), p))
            r = commands(clf, frames, [s.label for s in samples])
            out[name][ps.name] = r
            row.append(f"{_pct(r['right'])} / {_pct(r['wrong'])}")
        rows.append(row)
    _table("framings: right / wrong commands per frame (%)", ["framing"] + [ps.name for ps in sets], rows)
    return out


FILTERS = {  # --filter-sweep: the shipped filter against others, on the same predictions
    "shipped: enter 3/5, switch 5/6, let go 7/8": FilterConfig(),
    "before issue 16: enter 4/5, let go 5/6": FilterConfig(min_votes=4, release_window=6, release_votes=5),
    "enter 4 of 5": FilterConfig(min_votes=4),
    "let go 5 of 6": FilterConfig(release_window=6, release_votes=5),
    "switch 4 of 6 (a 4-frame flicker switches)": FilterConfig(switch_votes=4),
    "enter 5 of 6": FilterConfig(window=6, min_votes=5),
}


def section_video(clf: GestureClassifier, sets: list[PersonSet], chains: int, sweep: bool) -> dict:
    out, rows, videos = {}, [], {}
    for ps in sets:
        t = time.perf_counter()
        videos[ps.name] = person_videos(clf, ps, seed=0, chains=chains, max_angle=30.0)
        r = judge_videos(videos[ps.name], ps.name)
        r["seconds"] = round(time.perf_counter() - t, 1)
        out[ps.name] = r
        rows.append([ps.name, r["videos"], r["gestures"], r["missed"], r["wrong"], r["extra"],
                     f"{r['latency_median_ms']:.0f}" if r["latency_median_ms"] is not None else "-",
                     f"{r['latency_max_ms']:.0f}" if r["latency_max_ms"] is not None else "-"])
    _table("webcam videos (mp4, 30 frames/s): events", ["set", "videos", "gestures", "missed", "wrong", "extra",
                                                       "latency med ms", "max ms"], rows)
    for ps in sets:
        for d in out[ps.name]["details"][:12]:
            print(f"  {ps.name}: {d}")
    if sweep:
        rows = []
        for name, cfg in FILTERS.items():
            rs = [judge_videos(videos[ps.name], ps.name, cfg) for ps in sets]
            rows.append([name] + [f"{r['missed']}/{r['wrong']}/{r['extra']} ({r['latency_median_ms']:.0f} ms)" for r in rs])
        _table("filter variants on the same videos: missed/wrong/extra (median latency)",
               ["filter"] + [ps.name for ps in sets], rows)
    return out


def section_adapt(sets: list[PersonSet], bases: dict[str, Path], per_class: int) -> dict:
    from hsi.vision.training.adapt import AdaptConfig, UserFrames, adapt

    out, rows = {}, []
    kojak = next(ps for ps in sets if ps.name == "kojak")
    subject = [read_image(s.path) for s in kojak.split.test]
    subject_labels = [s.label for s in kojak.split.test]
    for ps in sets:
        if ps.name == "kojak":
            continue
        base = bases.get(ps.name, KOJAK_ONLY)
        by: dict[str, list] = {}
        for s in sorted(ps.split.train, key=lambda s: (s.label, str(s.path.parent), s.frame)):
            if len(by.setdefault(s.label, [])) < per_class:  # the first frames of each gesture
                by[s.label].append(read_image(s.path))
        test = ps.split.test
        frames, labels = [read_image(s.path) for s in test], [s.label for s in test]
        before_clf = GestureClassifier.load(base)
        before = commands(before_clf, frames, labels)
        before_subj = commands(before_clf, subject, subject_labels)
        out_path = ROOT / "runs" / "vision" / f"adapted_{ps.name}.pt"
        out_path.parent.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        # holdout 0: judged below on the person's own held-out blocks, not on the user's frames
        m = adapt(UserFrames(by, f"{ps.name} train blocks, first {per_class} per class"), out=out_path,
                  weights=base, cfg=AdaptConfig(holdout=0.1), log=lambda *_: None)
        secs = time.perf_counter() - t
        after_clf = GestureClassifier.load(out_path)
        after = commands(after_clf, frames, labels)
        after_subj = commands(after_clf, subject, subject_labels)
        out[ps.name] = {"base": str(base), "frames_per_class": {g: len(v) for g, v in by.items()}, "seconds": round(secs, 1),
                        "person_before": before, "person_after": after, "kojak_before": before_subj,
                        "kojak_after": after_subj, "manifest": m}
        rows.append([ps.name, Path(base).name, f"{secs:.0f}", f"{_pct(before['right'])} -> {_pct(after['right'])}",
                     f"{_pct(before['wrong'])} -> {_pct(after['wrong'])}",
                     f"{_pct(before['unknown_wrong'])} -> {_pct(after['unknown_wrong'])}",
                     f"{_pct(before_subj['right'])} -> {_pct(after_subj['right'])}"])
    _table(f"hsi adapt, {per_class} frames per gesture of a person the base never saw (per frame, %)",
           ["new person", "base", "seconds", "their frames right", "wrong", "unknown->cmd", "kojak test right"], rows)
    return out


def section_speed(clf: GestureClassifier, sets: list[PersonSet]) -> dict:
    torch.set_num_threads(1)
    rng = np.random.default_rng(2)
    ps = sets[0]
    frames = [place(binary(read_image(s.path)), random_placement(rng)) for s in _sample(ps.split.test, 60, rng)]

    def med(fn) -> float:
        for f in frames[:10]:
            fn(f)
        meds = []
        for _ in range(5):
            ts = []
            for f in frames:
                t = time.perf_counter()
                fn(f)
                ts.append(time.perf_counter() - t)
            meds.append(float(np.median(ts)))
        return min(meds) * 1e3

    r = {"preprocess_ms": med(analyse), "predict_ms": med(clf.predict),
         "weights_bytes": Path(clf.path).stat().st_size if clf.path else None}
    _table("speed (one thread, 640x480 webcam frames; lowest of five medians)", ["preprocess ms", "predict ms", "weights KiB"],
           [[f"{r['preprocess_ms']:.2f}", f"{r['predict_ms']:.2f}", f"{(r['weights_bytes'] or 0) / 1024:.0f}"]])
    return r


def markdown(r: dict) -> str:
    """The tables of docs/results.md from a result (``--markdown FILE.json`` prints them)."""
    out = []
    if "frames" in r:
        out += ["| per frame, held-out (%) | hand frames | right | abstained | wrong | unknown gestures commanded | right per class |",
                "|---|---|---|---|---|---|---|"]
        for name, res in r["frames"].items():
            for how, x in res.items():
                per = ", ".join(f"{g} {_pct(v)}" for g, v in x["per_class_right"].items())
                out.append(f"| {name}, {how} | {x['hand_frames']} | {_pct(x['right'])} | {_pct(x['abstained'])} | "
                           f"{_pct(x['wrong'])} | {_pct(x['unknown_wrong'])} ({x['unknown_frames']}) | {per} |")
        out.append("")
    if "framing" in r:
        names = list(next(iter(r["framing"].values())))
        out += ["| framing: right / wrong per frame (%) | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
        for f, res in r["framing"].items():
            out.append(f"| {f} | " + " | ".join(f"{_pct(res[n]['right'])} / {_pct(res[n]['wrong'])}" for n in names) + " |")
        out.append("")
    if "video" in r:
        out += ["| webcam videos (mp4) | videos | gestures shown | unknown-gesture holds | missed | wrong | extra | latency median / max |",
                "|---|---|---|---|---|---|---|---|"]
        for name, x in r["video"].items():
            out.append(f"| {name} | {x['videos']} | {x['gestures']} | {x['unknown_segments']} | {x['missed']} | {x['wrong']} | "
                       f"{x['extra']} | {x['latency_median_ms']:.0f} / {x['latency_max_ms']:.0f} ms |")
        out.append("")
    if "adapt" in r:
        out += ["| `hsi adapt`, 40 frames per gesture + 40 None | base | seconds | their held-out frames right | "
                "their unknown gestures commanded | kojak's test blocks right |", "|---|---|---|---|---|---|"]
        for name, x in r["adapt"].items():
            b, a, kb, ka = x["person_before"], x["person_after"], x["kojak_before"], x["kojak_after"]
            out.append(f"| {name} | {Path(x['base']).name} | {x['seconds']:.0f} | {_pct(b['right'])} → {_pct(a['right'])} | "
                       f"{_pct(b['unknown_wrong'])} → {_pct(a['unknown_wrong'])} | {_pct(kb['right'])} → {_pct(ka['right'])} |")
        out.append("")
    if "speed" in r:
        x = r["speed"]
        out += [f"Speed, one thread, 640×480: preprocessing {x['preprocess_ms']:.2f} ms, whole `predict` "
                f"{x['predict_ms']:.2f} ms; weights {x['weights_bytes'] / 1024:.0f} KiB.", ""]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", type=Path, default=None, help="weights to judge (default: the shipped ones)")
    ap.add_argument("--sections", default="frames,framing,video,adapt,speed")
    ap.add_argument("--json-out", type=Path, default=ROOT / "runs" / "vision" / "recognition.json")
    ap.add_argument("--adapt-base", action="append", default=[], metavar="NAME=FILE",
                    help="base weights for adapting to NAME (a model trained without NAME)")
    ap.add_argument("--quick", action="store_true", help="fewer frames and chains (a smoke run)")
    ap.add_argument("--filter-sweep", action="store_true", help="video: also judge other temporal filters")
    ap.add_argument("--markdown", type=Path, default=None, metavar="FILE.json",
                    help="print the tables of docs/results.md from an earlier result and exit")
    a = ap.parse_args(argv)
    if a.markdown is not None:
        print(markdown(json.loads(a.markdown.read_text())))
        return 0
    torch.set_num_threads(1)
    clf = GestureClassifier.load(a.weights, threads=1)
    sets = available_sets()
    n = 150 if a.quick else 600
    bases = {k: Path(v) for k, v in (x.split("=", 1) for x in a.adapt_base)}
    result = {"weights": str(clf.path), "sets": [ps.name for ps in sets], "torch_threads": 1}
    for name in a.sections.split(","):
        t = time.perf_counter()
        if name == "frames":
            result["frames"] = section_frames(clf, sets, n)
        elif name == "framing":
            result["framing"] = section_framing(clf, sets, n // 3)
        elif name == "video":
            result["video"] = section_video(clf, sets, 1 if a.quick else 3, a.filter_sweep)
        elif name == "adapt":
            result["adapt"] = section_adapt(sets, bases, 40)
        elif name == "speed":
            result["speed"] = section_speed(clf, sets)
        else:
            print(f"unknown section {name!r}", file=sys.stderr)
            return 2
        print(f"  ({name}: {time.perf_counter() - t:.0f} s)")
    a.json_out.parent.mkdir(parents=True, exist_ok=True)
    a.json_out.write_text(json.dumps(result, indent=2, default=str) + "\n")
    print(f"\nwrote {a.json_out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
