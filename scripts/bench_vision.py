"""Vision figures: held-out accuracy per class, the shift suites before and after the hand-centred
pipeline, the reject rule's accuracy/coverage curve, the temporal filter on transitions and flicker,
`hsi adapt` on simulated new users, latency per frame with one thread, weights size, testbeds.

    python scripts/bench_vision.py [--weights FILE] [--data DIR] [--json-out FILE] [--quick]
    python scripts/bench_vision.py --before-code DIR   # (re)measure the "before" column, see below

Prints tables and writes JSON (default runs/vision/bench.json). Latency: batch 1, one torch thread,
the lowest of five medians of 60 calls (the machine is shared); "predict" is the whole
`GestureClassifier.predict` (pipeline + network + reject rule) on a frame of the size named.

"before" = the code and weights before issue 7 (commit 2e82d55: centre crop, no hand finding,
no reject rule) judged on the very same suite frames; it was measured with `--before-code` on a
`git archive 2e82d55` tree and is read from weights/comparison/shift_before.json.
"""

from __future__ import annotations

import argparse
import json
import pickle
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsi import GESTURES  # noqa: E402
from hsi.vision.classifier import GestureClassifier, reject_reason  # noqa: E402
from hsi.vision.config import FilterConfig  # noqa: E402
from hsi.sources import read_image  # noqa: E402
from hsi.vision.dataset import DatasetError  # noqa: E402
from hsi.vision.eyes import FrameBank, VisionEyes  # noqa: E402
from hsi.vision.preprocess import silhouette  # noqa: E402
from hsi.vision.render import HandRenderer, render, render_frame  # noqa: E402
from hsi.vision.training.bench import (FlickerSource, SuiteVideo, flicker_cases, play, run_bench,  # noqa: E402
                                      run_flicker_bench, score, transition_scripts)
from hsi.vision.training.evaluate import heldout_split  # noqa: E402
from hsi.vision.training.shift import Suite, abstain_suite, real_suites, rendered_suite  # noqa: E402

BEFORE = ROOT / "weights" / "comparison" / "shift_before.json"
OLD_FILTER = FilterConfig(switch_window=5, switch_votes=4, switch_confidence=0.5, release_window=5, release_votes=4)


def _median_ms(fn, n: int) -> float:
    """The lowest of five medians of n/5 timed calls each (after warm-up): on a machine shared with
    other jobs the quietest stretch is the closest to the cost of the call itself."""
    for _ in range(20):
        fn()
    medians = []
    for _ in range(5):
        ts = []
        for _ in range(max(1, n // 5)):
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
        medians.append(np.median(ts))
    return float(min(medians) * 1e3)


# --- accuracy --------------------------------------------------------------------------------------


def judge(clf: GestureClassifier, frames: list, labels: list[str]) -> dict:
    """Raw (argmax) accuracy per class, and what the commands would be after the reject rule:
    right, abstained (None), wrong."""
    preds = [p for i in range(0, len(frames), 64) for p in clf.predict_batch(frames[i : i + 64])]
    raw = [p.raw for p in preds]
    cmd = [p.gesture for p in preds]
    n = len(labels)
    out = {"n": n, "accuracy": float(np.mean([r == t for r, t in zip(raw, labels)])),
           "recall": {g: float(np.mean([r == g for r, t in zip(raw, labels) if t == g])) for g in GESTURES if g in labels},
           "command_right": float(np.mean([c == t for c, t in zip(cmd, labels)])),
           "abstained": float(np.mean([c == "None" and t != "None" for c, t in zip(cmd, labels)])),
           "command_wrong": float(np.mean([c not in (t, "None") for c, t in zip(cmd, labels)]))}
    errors: dict[str, int] = {}
    for r, t in zip(raw, labels):
        if r != t:
            errors[f"{t}->{r}"] = errors.get(f"{t}->{r}", 0) + 1
    out["top_errors"] = dict(sorted(errors.items(), key=lambda kv: -kv[1])[:5])
    return out


def heldout(clf: GestureClassifier, split) -> dict:
    out = {}
    for which in ("test", "val"):
        samples = getattr(split, which)
        out[which] = judge(clf, [read_image(s.path) for s in samples], [s.label for s in samples])
    return out


def make_suites(split) -> dict[str, Suite]:
    suites = {s.name: s for s in real_suites(split.test)}
    r = rendered_suite()
    suites[r.name] = r
    suites |= {f"abstain_{k}": s for k, s in abstain_suite(split.test).items()}
    return suites


def reject_curve(clf: GestureClassifier, frames: list, labels: list[str]) -> list[dict]:
    """Accepted accuracy and coverage as the confidence threshold moves (margin and geometry
    rules as configured) over hand frames; and the share of must-abstain frames still commanded."""
    x, geoms = clf.analyse(frames) if frames else (None, [])
    probs = np.concatenate([clf._probs(x[i : i + 256]) for i in range(0, len(x), 256)])
    out = []
    for tau in (0.0, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99):
        cfg = clf.reject.model_copy(update={"min_confidence": tau})
        acc, n_acc, wrong_none = [], 0, 0
        for p, g, t in zip(probs, geoms, labels):
            i = int(p.argmax())
            ok = i != GESTURES.index("None") and reject_reason(p, g, cfg) is None
            if t == "None":
                wrong_none += ok
            elif ok:
                acc.append(GESTURES[i] == t)
        hands = sum(t != "None" for t in labels)
        out.append({"min_confidence": tau, "coverage": len(acc) / max(1, hands),
                    "accepted_accuracy": float(np.mean(acc)) if acc else None,
                    "abstain_frames_commanded": wrong_none / max(1, len(labels) - hands)})
    return out


# --- the temporal filter ---------------------------------------------------------------------------


def filter_bench(clf: GestureClassifier, split) -> dict:
    torch.set_num_threads(1)
    out = {"fps": 30.0, "transition_scripts": len(transition_scripts()), "flicker_cases": len(flicker_cases())}
    rng = np.random.default_rng(77)
    rendered_sub = lambda g: render(g, rng)  # noqa: E731
    test_by = {}
    for s in split.test:
        test_by.setdefault(s.label, []).append(s.path)
    cache: dict = {}

    def real_sub(g):
        p = test_by[g][int(rng.integers(len(test_by[g])))]
        if p not in cache:
            cache[p] = silhouette(read_image(p), clf.preprocess_cfg)
        return cache[p]

    for name, cfg in (("hysteresis", FilterConfig()), ("no_hysteresis", OLD_FILTER)):
        r = {}
        s = run_bench(lambda i: VisionEyes(clf, seed=100 + i, filter_cfg=cfg))
        r["transitions_rendered"] = s.summary() | {"details": s.details[:10]}
        s = run_bench(lambda i: VisionEyes(clf, frames=FrameBank(split.test, seed=i, name="test blocks"), filter_cfg=cfg))
        r["transitions_real"] = s.summary() | {"details": s.details[:10]}
        s = run_flicker_bench(lambda i, fl: VisionEyes(clf, frames=FlickerSource(HandRenderer(300 + i), fl, rendered_sub),
                                                       filter_cfg=cfg))
        r["flicker_rendered"] = s.summary() | {"details": s.details[:10]}
        s = run_flicker_bench(lambda i, fl: VisionEyes(clf, frames=FlickerSource(
            FrameBank(split.test, seed=50 + i, name="test blocks"), fl, real_sub), filter_cfg=cfg))
        r["flicker_real"] = s.summary() | {"details": s.details[:10]}
        out[name] = r
    return out


def pipeline_videos(clf: GestureClassifier, suites: dict[str, Suite]) -> dict:
    """Other pipelines' "videos": a suite's consecutive held-out frames played through the eyes,
    cut straight between gestures. The issue's failing video (`Palm Fist Palm Fist Palm`), a held
    `Peace`, and every transition script; events compared with the script."""
    torch.set_num_threads(1)
    video = [("None", 0.5)] + [(g, 1.5) for g in ("Palm", "Fist", "Palm", "Fist", "Palm")] + [("None", 0.5)]
    held = [("None", 0.5), ("Peace", 4.0), ("None", 0.5)]
    out = {}
    for name in ("bg_elim", "skin_mask", "other_edge", "scale"):
        s = suites[name]
        r = {}
        for case, script in (("palm_fist_video", video), ("peace_held", held)):
            events = play(VisionEyes(clf, frames=SuiteVideo(s.frames, s.labels)), script)
            r[case] = {"expected": [g for g, _ in script if g != "None"], "events": [e.gesture for e in events]}
        total = run_bench(lambda i: VisionEyes(clf, frames=SuiteVideo(s.frames, s.labels)))
        r["transitions"] = total.summary() | {"details": total.details[:6]}
        out[name] = r
    return out


# --- hsi adapt on simulated new users --------------------------------------------------------------


def adapt_bench(clf: GestureClassifier, split, threads: int = 1) -> dict:
    """A new user simulated twice: (1) the background-elimination pipeline (suite `bg_elim`) on
    the *validation* blocks gives the user's 40 frames per class, judged on `bg_elim` of the test
    blocks; (2) rendered hands of the unseen anatomy, 40 per class, judged on `rendered_suite`'s
    other seed. The subject's test blocks before/after come from the adapt manifest."""
    from hsi.vision.training.adapt import UserFrames, adapt

    torch.set_num_threads(threads)
    test_bg = real_suites(split.test, names=["bg_elim"])[0]
    val_bg = real_suites(split.val, seed=1234, names=["bg_elim"])[0]
    unseen_test = rendered_suite()
    unseen_user = rendered_suite(n_per_class=40, seed=4321)
    out = {}
    for name, user_suite, judge_suite in (("bg_elim", val_bg, test_bg), ("unseen_anatomy", unseen_user, unseen_test)):
        by: dict[str, list] = {}
        for f, g in zip(user_suite.frames, user_suite.labels):
            if len(by.setdefault(g, [])) < 40:
                by[g].append(f)
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            m = adapt(UserFrames(by, f"simulated user: {name}"), out=Path(d) / "user.pt", weights=clf.path, log=lambda *_: None)
            wall = time.perf_counter() - t
            after = GestureClassifier.load(Path(d) / "user.pt")
            out[name] = {"frames_per_class": {g: len(v) for g, v in by.items()}, "wall_s": round(wall, 1),
                         "torch_threads": threads,
                         "suite_before": judge(clf, judge_suite.frames, judge_suite.labels),
                         "suite_after": judge(after, judge_suite.frames, judge_suite.labels),
                         "held_out_user_before": m["held_out_user_frames"]["before"],
                         "held_out_user_after": m["held_out_user_frames"]["after"],
                         "subject_test_before": m["subject_test_blocks"]["before"],
                         "subject_test_after": m["subject_test_blocks"]["after"],
                         "subject_drop_points": m["subject_test_blocks"]["accuracy_drop_points"]}
    torch.set_num_threads(1)
    return out


# --- speed, size, testbeds -------------------------------------------------------------------------


def latency(clf: GestureClassifier, n: int) -> dict:
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    cam = render_frame("Peace", rng, shape=(480, 640))
    cam_bgr = np.repeat(cam[:, :, None], 3, axis=2)
    data = np.zeros((576, 640), np.uint8)
    data[:, 32:608] = cv2_resize(render_frame("Palm", rng, shape=(576, 576)), 576)
    x = clf.inputs([cam_bgr])
    net = clf._net()
    with torch.inference_mode():
        model_ms = _median_ms(lambda: net(x), n)
        eager_ms = _median_ms(lambda: clf.model(x), n)
    return {"threads": 1, "model_ms": model_ms, "model_eager_ms": eager_ms,
            "preprocess_640x480_bgr_ms": _median_ms(lambda: clf.analyse([cam_bgr]), n),
            "predict_640x480_bgr_ms": _median_ms(lambda: clf.predict(cam_bgr), n),
            "predict_640x576_dataset_ms": _median_ms(lambda: clf.predict(data), n),
            "predict_100x89_mask_ms": _median_ms(lambda: clf.predict(cv2_resize(cam, 100, 89)), n)}


def cv2_resize(img: np.ndarray, w: int, h: int | None = None) -> np.ndarray:
    import cv2

    return cv2.resize(img, (w, h or w), interpolation=cv2.INTER_NEAREST)


def hsi_run_wall_times(data: str | None, repeats: int) -> dict:
    """`hsi run --world testbedN` as a user types it (rendered frames through the classifier, and
    real silhouettes with --frames): median wall time of the whole command, and its summary."""
    from hsi.vision.dataset import find_data_dir

    out = {}
    try:
        frames = str(find_data_dir(data))
    except DatasetError:
        frames = None
    for world in ("testbed1", "testbed2", "testbed3"):
        for name, extra in (("rendered", []), ("real_frames", ["--frames", frames] if frames else None)):
            if extra is None:
                out[f"{world}_{name}"] = {"error": "no dataset folder"}
                continue
            walls, summary = [], {}
            for _ in range(repeats):
                t = time.perf_counter()
                p = subprocess.run([sys.executable, "-m", "hsi", "run", "--world", world, "--transport", "memory",
                                    "--no-out", "--json", *extra], capture_output=True, text=True, timeout=300, cwd=ROOT)
                walls.append(time.perf_counter() - t)
                summary = json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0 else {"error": p.stderr.strip()}
            out[f"{world}_{name}"] = {"wall_time_s": round(float(np.median(walls)), 2), "success": summary.get("success"),
                                      "gestures": summary.get("gestures"), "error": summary.get("error")}
    return out


# --- "before": the old code on the same suite frames ---------------------------------------------

_OLD_JUDGE = r'''
import json, pickle, sys
sys.path.insert(0, sys.argv[1])
import numpy as np, torch
torch.set_num_threads(1)
from hsi.vision.classifier import GestureClassifier
clf = GestureClassifier.load(sys.argv[1] + "/weights/gesture_squeezenet.pt")
suites = pickle.load(open(sys.argv[2], "rb"))
out = {}
for name, (frames, labels) in suites.items():
    pred = [p.gesture for i in range(0, len(frames), 64) for p in clf.predict_batch(frames[i:i + 64])]
    out[name] = {"n": len(labels), "accuracy": float(np.mean([p == t for p, t in zip(pred, labels)])),
                 "recall": {g: float(np.mean([p == g for p, t in zip(pred, labels) if t == g])) for g in sorted(set(labels))},
                 "command_wrong": float(np.mean([p not in (t, "None") for p, t in zip(pred, labels)]))}
json.dump(out, open(sys.argv[3], "w"), indent=1)
'''


def measure_before(code_dir: str, split, commit: str) -> dict:
    suites = make_suites(split)
    with tempfile.TemporaryDirectory() as d:
        pk, js, script = Path(d) / "s.pkl", Path(d) / "o.json", Path(d) / "judge.py"
        pickle.dump({k: (s.frames, s.labels) for k, s in suites.items()}, open(pk, "wb"))
        script.write_text(_OLD_JUDGE)
        subprocess.run([sys.executable, str(script), code_dir, str(pk), str(js)], check=True, timeout=1800)
        res = json.loads(js.read_text())
    return {"code": f"commit {commit} (git archive), its weights/gesture_squeezenet.pt", "suites": res}


# --- tables ----------------------------------------------------------------------------------------


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f}"


def print_tables(res: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console(width=190)
    t = Table(title="held-out blocks of the training subject (raw argmax; commands after the reject rule)")
    for c in ("split", "n", "accuracy %", *GESTURES[:-1], "command right %", "abstained %", "command wrong %"):
        t.add_column(c, justify="right")
    for which, h in res.get("heldout", {}).items():
        t.add_row(which, str(h["n"]), _pct(h["accuracy"]), *[_pct(h["recall"].get(g)) for g in GESTURES[:-1]],
                  _pct(h["command_right"]), _pct(h["abstained"]), _pct(h["command_wrong"]))
    con.print(t)

    before = res.get("shift_before", {}).get("suites", {})
    t = Table(title="shift suites on the test blocks: before (old pipeline and model) -> after (per-class recall after)")
    for c in ("suite", "n", "before %", "after %", *GESTURES[:-1], "wrong cmd before %", "wrong cmd after %", "abstained %"):
        t.add_column(c, justify="right")
    for name, s in res.get("suites", {}).items():
        b = before.get(name, {})
        rec = [_pct(s["recall"].get(g)) for g in GESTURES[:-1]]
        t.add_row(name, str(s["n"]), _pct(b.get("accuracy")), _pct(s["accuracy"] if not name.startswith("abstain")
                                                                   else s["command_right"]),
                  *rec, _pct(b.get("command_wrong")), _pct(s["command_wrong"]), _pct(s["abstained"]))
    con.print(t)

    t = Table(title="reject rule: confidence threshold -> coverage and accepted accuracy (test blocks + shift suites), "
                    "and must-abstain frames still commanded")
    for c in ("min_confidence", "coverage %", "accepted accuracy %", "abstain frames commanded %"):
        t.add_column(c, justify="right")
    for r in res.get("reject_curve", []):
        t.add_row(f"{r['min_confidence']:.2f}", _pct(r["coverage"]), _pct(r["accepted_accuracy"]),
                  _pct(r["abstain_frames_commanded"]))
    con.print(t)

    t = Table(title="temporal filter at 30 fps: expected / false / missed events, latency median / max (ms)")
    for c in ("filter", "bench", "expected", "false", "missed", "median ms", "max ms"):
        t.add_column(c, justify="right")
    for name in ("hysteresis", "no_hysteresis"):
        for bench, f in res.get("filter", {}).get(name, {}).items():
            t.add_row(name, bench, str(f["expected"]), str(f["false"]), str(f["missed"]),
                      f"{f['latency_median_ms']:.0f}" if f["latency_median_ms"] is not None else "-",
                      f"{f['latency_max_ms']:.0f}" if f["latency_max_ms"] is not None else "-")
    con.print(t)

    t = Table(title="other pipelines' videos (consecutive held-out frames through a shift suite, straight cuts): "
                    "events emitted")
    for c in ("suite", "Palm Fist Palm Fist Palm", "Peace held 4 s", "transitions: expected / false / missed"):
        t.add_column(c, justify="right")
    for name, r in res.get("pipeline_videos", {}).items():
        tr = r["transitions"]
        t.add_row(name, " ".join(r["palm_fist_video"]["events"]) or "-", " ".join(r["peace_held"]["events"]) or "-",
                  f"{tr['expected']} / {tr['false']} / {tr['missed']}")
    con.print(t)

    t = Table(title="hsi adapt, 40 frames per class, simulated new users")
    for c in ("user", "wall s", "suite before %", "suite after %", "held-out user before -> after %",
              "subject test before -> after %"):
        t.add_column(c, justify="right")
    for name, a in res.get("adapt", {}).items():
        t.add_row(name, f"{a['wall_s']:.1f} ({a['torch_threads']} thr)", _pct(a["suite_before"]["accuracy"]),
                  _pct(a["suite_after"]["accuracy"]),
                  f"{_pct(a['held_out_user_before'].get('accuracy'))} -> {_pct(a['held_out_user_after'].get('accuracy'))}",
                  f"{_pct(a['subject_test_before']['accuracy'])} -> {_pct(a['subject_test_after']['accuracy'])}")
    con.print(t)

    t = Table(title="speed and size (one torch thread)")
    t.add_column("figure")
    t.add_column("value", justify="right")
    lat = res.get("latency", {})
    for k, v in lat.items():
        if k != "threads":
            t.add_row(k, f"{v:.2f} ms")
    t.add_row("weights on disk", f"{res['weights_bytes'] / 1024:.0f} KiB")
    for name, r in res.get("hsi_run", {}).items():
        value = f"{r['wall_time_s']:.2f} s, {'success' if r['success'] else 'FAILED'}" if "wall_time_s" in r else r["error"]
        t.add_row(f"hsi run --world {name}", value)
    con.print(t)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default=None)
    ap.add_argument("--data", default=None, help="dataset folder (default $HSI_DATA or ../shared/datasets/silhouettes)")
    ap.add_argument("--json-out", default="runs/vision/bench.json")
    ap.add_argument("--frames", type=int, default=300, help="frames per latency measurement (>= 200)")
    ap.add_argument("--quick", action="store_true", help="skip hsi adapt and the testbed runs")
    ap.add_argument("--before-code", default=None, help="a tree of the old code (git archive 2e82d55): measure the "
                    "before column into weights/comparison/shift_before.json and stop")
    ap.add_argument("--before-commit", default="2e82d55")
    args = ap.parse_args(argv)
    try:
        _, split = heldout_split(args.data)
    except DatasetError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.before_code:
        BEFORE.parent.mkdir(parents=True, exist_ok=True)
        BEFORE.write_text(json.dumps(measure_before(args.before_code, split, args.before_commit), indent=1) + "\n")
        print(f"written {BEFORE}")
        return 0
    try:
        clf = GestureClassifier.load(args.weights, threads=1)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    import os

    res: dict = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch {torch.__version__}",
                 "load_average_at_start": os.getloadavg(),
                 "weights": str(clf.path), "weights_bytes": clf.path.stat().st_size, "input_size": clf.input_size,
                 "reject": clf.reject.model_dump(), "filter": {}}
    res["heldout"] = heldout(clf, split)
    suites = make_suites(split)
    res["suites"] = {name: judge(clf, s.frames, s.labels) for name, s in suites.items()}
    if BEFORE.is_file():
        res["shift_before"] = json.loads(BEFORE.read_text())
    pooled_f = [read_image(s.path) for s in split.test]
    pooled_l = [s.label for s in split.test]
    for s in suites.values():
        pooled_f += s.frames
        pooled_l += s.labels
    res["reject_curve"] = reject_curve(clf, pooled_f, pooled_l)
    res["latency"] = latency(clf, max(200, args.frames))
    res["filter"] = filter_bench(clf, split)
    res["pipeline_videos"] = pipeline_videos(clf, suites)
    if not args.quick:
        res["adapt"] = adapt_bench(clf, split)
        res["hsi_run"] = hsi_run_wall_times(args.data, repeats=1)
    res["bench_seconds"] = round(time.perf_counter() - t0, 1)
    res["load_average_at_end"] = os.getloadavg()
    print_tables(res)
    out = Path(args.json_out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"JSON written to {out} ({res['bench_seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
