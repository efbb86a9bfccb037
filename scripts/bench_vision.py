"""Vision figures: held-out accuracy per class, latency (1 and 2 threads), pipeline fps, weights size,
and the temporal filter's false/missed events and latency on the scripted transition bench.

    python scripts/bench_vision.py [--weights FILE] [--data DIR] [--json-out FILE] [--quick]

Prints a table and writes JSON (default runs/vision/bench.json). Latency: median of >= 200 batch-1
frames after warm-up; "model" is the network alone on a preprocessed input, "predict" is the whole
`GestureClassifier.predict` on a 640x480 BGR camera-sized frame (pipeline + network).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi import GESTURES  # noqa: E402
from hsi.vision.training.bench import run_bench, transition_scripts  # noqa: E402
from hsi.vision.classifier import GestureClassifier  # noqa: E402
from hsi.vision.dataset import DatasetError  # noqa: E402
from hsi.vision.training.evaluate import evaluate_heldout, heldout_split  # noqa: E402
from hsi.vision.eyes import FrameBank, VisionEyes  # noqa: E402
from hsi.vision.render import Hand, render  # noqa: E402


def _median_ms(fn, n: int) -> float:
    for _ in range(20):
        fn()
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts) * 1e3)


def latency(clf: GestureClassifier, threads: int, n: int) -> dict:
    torch.set_num_threads(threads)
    rng = np.random.default_rng(0)
    frame = np.zeros((480, 640, 3), np.uint8)
    sil = render("Peace", rng)
    frame[:, 80:560] = cv2_resize(sil, 480)[:, :, None]
    x = clf.inputs([frame])  # (1, 1, S, S)
    with torch.inference_mode():
        model_ms = _median_ms(lambda: clf.model(x), n)
    predict_ms = _median_ms(lambda: clf.predict(frame), n)
    return {"threads": threads, "model_ms": model_ms, "predict_ms": predict_ms}


def cv2_resize(img: np.ndarray, side: int) -> np.ndarray:
    import cv2

    return cv2.resize(img, (side, side), interpolation=cv2.INTER_NEAREST)


def pipeline_fps(clf: GestureClassifier, frames: int) -> dict:
    """Frames/s of VisionEyes end to end (render + pipeline + classifier + filter), one thread."""
    torch.set_num_threads(1)
    eyes = VisionEyes(clf, seed=0)
    hand_only = Hand(seed=0)
    t = time.perf_counter()
    for i in range(frames):
        eyes.see(GESTURES[(i // 30) % 6], i / 30)
    full = frames / (time.perf_counter() - t)
    t = time.perf_counter()
    for i in range(frames):
        hand_only.frame(GESTURES[(i // 30) % 6], i / 30)
    render_only = frames / (time.perf_counter() - t)
    # the camera path: a 640x480 frame with a hand through predict + filter, without rendering
    frame = np.zeros((480, 640, 3), np.uint8)
    frame[:, 80:560] = cv2_resize(render("Palm", np.random.default_rng(1)), 480)[:, :, None]
    live = VisionEyes(clf, seed=0)
    t = time.perf_counter()
    for i in range(frames):
        live.see_frame(frame, i / 30)
    camera = frames / (time.perf_counter() - t)
    return {"rendered_eyes_fps": full, "renderer_alone_fps": render_only, "camera_frame_fps": camera}


def filter_bench(clf: GestureClassifier, data_dir: str | None) -> dict:
    torch.set_num_threads(1)
    scripts = transition_scripts()
    out = {"scripts": len(scripts), "fps": 30.0}
    t = time.perf_counter()
    rendered = run_bench(lambda i: VisionEyes(clf, seed=100 + i), scripts)
    out["rendered"] = rendered.summary() | {"details": rendered.details[:20]}
    try:
        _, split = heldout_split(data_dir)
        real = run_bench(lambda i: VisionEyes(clf, frames=FrameBank(split.test, seed=i, name="test blocks")), scripts)
        out["real_test_blocks"] = real.summary() | {"details": real.details[:20]}
    except DatasetError as e:
        out["real_test_blocks"] = {"error": str(e)}
    out["seconds"] = time.perf_counter() - t
    return out


def hsi_run_wall_times(data: str | None, repeats: int = 3) -> dict:
    """`hsi run --world testbed3` as a user types it (zenoh, rendered frames through the classifier),
    and with real silhouettes (--frames): median wall time of the whole command, and its summary."""
    import subprocess

    from hsi.vision.dataset import find_data_dir

    out = {}
    try:
        frames = find_data_dir(data)
    except DatasetError:
        frames = None
    for name, extra in (("rendered", []), ("real_frames", ["--frames", str(frames)] if frames else None)):
        if extra is None:
            out[name] = {"error": "no dataset folder"}
            continue
        walls, summary = [], {}
        for _ in range(repeats):
            t = time.perf_counter()
            p = subprocess.run([sys.executable, "-m", "hsi", "run", "--world", "testbed3", "--no-out", "--json", *extra],
                               capture_output=True, text=True, timeout=300)
            walls.append(time.perf_counter() - t)
            summary = json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0 else {"error": p.stderr.strip()}
        out[name] = {"wall_time_s": round(float(np.median(walls)), 2), "success": summary.get("success"),
                     "gestures": summary.get("gestures")}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default=None)
    ap.add_argument("--data", default=None, help="dataset folder (default $HSI_DATA or ../shared/datasets/silhouettes)")
    ap.add_argument("--json-out", default="runs/vision/bench.json")
    ap.add_argument("--frames", type=int, default=300, help="frames per latency/fps measurement (>= 200)")
    args = ap.parse_args(argv)
    try:
        clf = GestureClassifier.load(args.weights)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    res: dict = {"machine": f"{platform.processor() or platform.machine()}, {torch.get_num_threads()} torch threads "
                 f"available, torch {torch.__version__}", "weights": str(clf.path),
                 "weights_bytes": clf.path.stat().st_size, "input_size": clf.input_size}
    manifest = clf.path.parent / "manifest.json"
    if manifest.is_file():
        res["manifest_sha256_matches"] = json.loads(manifest.read_text()).get("weights", {}).get("sha256") == \
            __import__("hsi.vision.weights", fromlist=["sha256"]).sha256(clf.path)
    try:
        torch.set_num_threads(2)
        for which in ("test", "val"):
            r = evaluate_heldout(clf, args.data, which)
            res[f"heldout_{which}"] = {"accuracy": r["accuracy"], "n": r["n"],
                                      "recall": {k: v["recall"] for k, v in r["per_class"].items()},
                                      "support": {k: v["support"] for k, v in r["per_class"].items()},
                                      "precision": {k: v["precision"] for k, v in r["per_class"].items()}}
    except DatasetError as e:
        res["heldout_test"] = {"error": str(e)}
    rng = np.random.default_rng(12345)
    imgs = [render(g, rng) for g in GESTURES for _ in range(40)]
    pred = [p.gesture for p in clf.predict_batch(imgs)]
    truth = [g for g in GESTURES for _ in range(40)]
    res["rendered_accuracy"] = float(np.mean([p == t for p, t in zip(pred, truth)]))
    n = max(200, args.frames)
    res["latency"] = [latency(clf, 1, n), latency(clf, 2, n)]
    res["pipeline"] = pipeline_fps(clf, n)
    res["filter"] = filter_bench(clf, args.data)
    res["hsi_run"] = hsi_run_wall_times(args.data)

    from rich.console import Console
    from rich.table import Table

    t = Table(title="hsi vision bench")
    t.add_column("figure")
    t.add_column("value", justify="right")
    for which in ("test", "val"):
        h = res.get(f"heldout_{which}", {})
        if "accuracy" in h:
            t.add_row(f"held-out {which} blocks accuracy (n={h['n']})", f"{h['accuracy']:.3f}")
            for k, v in h["recall"].items():
                if h["support"].get(k, 0) == 0:
                    continue  # e.g. None: predicted for some frame but never true here
                t.add_row(f"  {k} recall / precision", f"{v:.3f} / {h['precision'][k]:.3f}")
        elif h:
            t.add_row(f"held-out {which}", h["error"])
    t.add_row("rendered accuracy (280 frames)", f"{res['rendered_accuracy']:.3f}")
    for lat in res["latency"]:
        t.add_row(f"model latency, {lat['threads']} thread(s), batch 1, {clf.input_size}px", f"{lat['model_ms']:.2f} ms")
        t.add_row(f"predict() on 640x480 BGR, {lat['threads']} thread(s)", f"{lat['predict_ms']:.2f} ms")
    p = res["pipeline"]
    t.add_row("pipeline fps: render+classify+filter (1 thread)", f"{p['rendered_eyes_fps']:.0f}")
    t.add_row("pipeline fps: 640x480 frame+classify+filter", f"{p['camera_frame_fps']:.0f}")
    t.add_row("weights size on disk", f"{res['weights_bytes'] / 1024:.0f} KiB")
    for name in ("rendered", "real_test_blocks"):
        f = res["filter"][name]
        if "error" in f:
            t.add_row(f"filter bench ({name})", f["error"])
            continue
        t.add_row(f"filter ({name}): expected / false / missed", f"{f['expected']} / {f['false']} / {f['missed']}")
        t.add_row(f"filter ({name}): latency median / max", f"{f['latency_median_ms']:.0f} / {f['latency_max_ms']:.0f} ms")
    for name, r in res["hsi_run"].items():
        value = f"{r['wall_time_s']:.2f} s, {'success' if r['success'] else 'FAILED'}" if "wall_time_s" in r else r["error"]
        t.add_row(f"hsi run --world testbed3 ({name}), whole command", value)
    Console().print(t)
    out = Path(args.json_out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"JSON written to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
