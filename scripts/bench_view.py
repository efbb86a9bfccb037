"""Benchmark a robot's camera view (`hsi.vision.view`): what the shipped classifier still reads in
it, by distance and aspect, on real held-out silhouettes; and what a projected frame costs.

    python scripts/bench_view.py [--per-class 10] [--seeds 3] [--weights weights/gesture_squeezenet.onnx]
                                 [--json runs/bench_view.json]

Frames: ``--per-class`` frames of each gesture from the held-out test blocks of the dataset (the
block split the shipped model was trained with), spread evenly over each class's blocks. Each is
projected with `project` along a sight straight ahead (bearing 0) at each distance and aspect of
the grid, under the default `ViewConfig` (160 x 120 px Pi camera v2, blur, noise and roll on),
once per seed. ``right`` is the share of frames whose most probable label is the true one (the
per-frame classification); ``command`` the share the reject rule lets through as the true
gesture; ``wrong`` the share commanded as another gesture (the figure that costs a swarm).
``raw`` rows are the same frames given to the classifier as they are. Timing: the median of
``project`` over 2000 frames at 1 m and at 4.9 m, for the dataset's 640 x 576 frames and for
a 240 x 240 rendered one.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi.sources import read_image  # noqa: E402
from hsi.vision.config import TrainConfig, ViewConfig  # noqa: E402
from hsi.vision.dataset import find_data_dir, list_samples  # noqa: E402
from hsi.vision.loader import load_classifier  # noqa: E402
from hsi.vision.training.data import split_blocks  # noqa: E402
from hsi.vision.view import Sight, project  # noqa: E402

DISTANCES = [0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 4.9]
ASPECTS = [1.0, -1.0, 0.7, 0.4, 0.2]


def held_out(per_class: int) -> tuple[list[np.ndarray], list[str]]:
    c = TrainConfig()
    test = split_blocks(list_samples(find_data_dir()), val_fraction=c.val_fraction, test_fraction=c.test_fraction,
                        block_frames=c.block_frames, guard_frames=c.guard_frames).test
    picked = []
    for label in sorted({s.label for s in test}):
        cls = [s for s in test if s.label == label]
        picked += [cls[int(k)] for k in np.linspace(0, len(cls) - 1, per_class)]
    return [read_image(s.path) for s in picked], [s.label for s in picked]


def score(clf, frames: list[np.ndarray], labels: list[str]) -> dict:
    preds = clf.predict_batch(frames)
    n = len(labels)
    return {"right": sum(p.raw == t for p, t in zip(preds, labels)) / n,
            "command": sum(p.gesture == t for p, t in zip(preds, labels)) / n,
            "wrong": sum(p.gesture not in (t, "None") for p, t in zip(preds, labels)) / n}


def timing(frame: np.ndarray, distance: float, cfg: ViewConfig, n: int = 2000) -> float:
    """Median time (ms) of one `project`, in batches of 100."""
    rng = np.random.default_rng(0)
    s = Sight(True, "", distance, 0.1, 0.7)
    times = []
    for _ in range(n // 100):
        t = time.perf_counter()
        for _ in range(100):
            project(frame, s, rng, cfg)
        times.append((time.perf_counter() - t) / 100)
    return statistics.median(times) * 1e3


def main(per_class: int, seeds: int, weights: str, out: Path | None) -> dict:
    cfg = ViewConfig()
    clf = load_classifier(weights)
    frames, labels = held_out(per_class)
    rows = [{"distance": None, "aspect": None, **score(clf, frames, labels)}]
    print(f"{len(frames)} held-out frames, {seeds} seeds; raw frames: right {rows[0]['right']:.2f}")
    print(f"{'aspect':>7} {'d (m)':>6} {'px high':>8} {'right':>6} {'command':>8} {'wrong':>6}")
    for aspect in ASPECTS:
        for d in DISTANCES:
            runs = []
            for seed in range(seeds):
                rng = np.random.default_rng(seed)
                runs.append(score(clf, [project(f, Sight(True, "", d, 0.0, aspect), rng, cfg) for f in frames], labels))
            row = {"distance": d, "aspect": aspect, "px_high": round(cfg.hand_size_m * (cfg.width / 2)
                   / np.tan(np.radians(cfg.fov_deg) / 2) / d, 1),
                   **{k: round(float(np.mean([r[k] for r in runs])), 4) for k in runs[0]}}
            rows.append(row)
            print(f"{aspect:7.2f} {d:6.2f} {row['px_high']:8.1f} {row['right']:6.2f} {row['command']:8.2f} {row['wrong']:6.2f}")
    rendered = np.zeros((240, 240), np.uint8)
    rendered[60:, 90:150] = 255
    ms = {f"{name}_{d}m": round(timing(f, d, cfg), 4) for name, f in [("dataset_640x576", frames[0]),
                                                                      ("rendered_240", rendered)] for d in (1.0, 4.9)}
    print("project, ms a frame:", ms)
    result = {"config": cfg.model_dump(), "frames": len(frames), "seeds": seeds, "weights": str(weights),
              "rows": rows, "project_ms": ms, "machine": platform.platform(), "python": platform.python_version()}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1))
        print(f"wrote {out}")
    return result


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-class", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--weights", default=str(Path(__file__).resolve().parents[1] / "weights" / "gesture_squeezenet.onnx"))
    ap.add_argument("--json", type=Path, default=Path("runs/bench_view.json"))
    a = ap.parse_args()
    main(a.per_class, a.seeds, a.weights, a.json)
