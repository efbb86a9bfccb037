"""Overhead-camera tracker figures: position and heading error, detection rate, time per frame.

    python scripts/bench_tracker.py [--world testbed3] [--frames 40] [--robots 10] [--seed 0]
                                    [--json-out runs/tracker/bench.json] [--quick]

For each camera below, renders ``--frames`` overhead frames (1280x960, supersampled, blurred,
noisy; `hsi.tracker.render`) of the world with ``--robots`` robots at random poses (inside the
arena, off the walls and each other, any heading), detects them and compares with the truth.
Two calibrations per camera: "exact" (the synthetic camera's own homography: the detector's
error alone) and "4 markers" (fitted from one frame of four reference markers near the arena
corners, `Calibration.from_markers`: what a user gets end to end). Errors are over every robot
detected; "detected" is the share of robots found (a robot not found publishes nothing);
"ms" is the median over frames of the best of 3 wall times of `MarkerTracker.detect` (one
OpenCV thread), "mm/px" the floor size of a pixel at the image centre.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi.config import WorldConfig, load_world  # noqa: E402
from hsi.tracker.aruco import MarkerTracker  # noqa: E402
from hsi.tracker.calibration import Calibration  # noqa: E402
from hsi.geometry import wrap  # noqa: E402
from hsi.tracker.render import PlacedMarker, arena_camera, random_poses, render, render_world, true_calibration  # noqa: E402

CAMERAS = {  # name -> (yaw deg, tilt deg): straight down, then two oblique mountings
    "nadir": (0.0, 0.0),
    "yaw 30, tilt 20": (30.0, 20.0),
    "yaw -120, tilt 35": (-120.0, 35.0),
}


def reference_calibration(world: WorldConfig, camera, rng: np.random.Generator) -> Calibration:
    """Calibrate as a user would: four reference markers (ids 46-49) squared to the arena,
    0.25 m in from its corners, one frame."""
    L, W, d = world.length, world.width, 0.25
    refs = {46: (d, d, 0.0), 47: (L - d, d, 0.0), 48: (L - d, W - d, 0.0), 49: (d, W - d, 0.0)}
    frame = render(camera, [PlacedMarker(i, x, y, t) for i, (x, y, t) in refs.items()], world=world, rng=rng)
    return Calibration.from_markers(frame, refs)


def ground_mm_per_px(calib: Calibration, camera) -> float:
    c = np.array([[(camera.width - 1) / 2, (camera.height - 1) / 2], [(camera.width + 1) / 2, (camera.height - 1) / 2]])
    a, b = calib.to_floor(c)
    return float(np.hypot(*(b - a)) * 1000)


def bench_camera(world: WorldConfig, name: str, frames: int, robots: int, seed: int) -> list[dict]:
    yaw, tilt = CAMERAS[name]
    camera = arena_camera(world, width=1280, height=960, yaw_deg=yaw, tilt_deg=tilt)
    rng = np.random.default_rng(seed)
    calibs = {"exact": true_calibration(camera), "4 markers": reference_calibration(world, camera, rng)}
    scenes = []
    for _ in range(frames):
        truth = random_poses(world, robots, rng)
        scenes.append((truth, render_world(world, truth, camera, rng=rng)))
    rows = []
    for calib_name, calib in calibs.items():
        tracker = MarkerTracker(calib)
        pos, head, ms, found = [], [], [], 0
        for truth, frame in scenes:
            runs = []
            for _ in range(3):  # best of 3: the other core of a shared machine adds noise
                t = time.perf_counter()
                seen = tracker.detect(frame)
                runs.append((time.perf_counter() - t) * 1000)
            ms.append(min(runs))
            found += len(seen)
            for robot, p in seen.items():
                x, y, theta = truth[robot]
                pos.append(math.hypot(p.x - x, p.y - y) * 1000)
                head.append(abs(math.degrees(wrap(p.theta - theta))))
        pos, head = np.array(pos), np.array(head)
        rows.append({
            "camera": name, "calibration": calib_name, "frames": frames, "robots": robots,
            "mm_per_px": round(ground_mm_per_px(calibs["exact"], camera), 2),
            "calib_rms_mm": round((calib.rms_error_m or 0.0) * 1000, 3),
            "pos_mm": {"median": float(np.median(pos)), "p95": float(np.percentile(pos, 95)), "max": float(pos.max())},
            "heading_deg": {"median": float(np.median(head)), "p95": float(np.percentile(head, 95)), "max": float(head.max())},
            "detected": found / (frames * robots),
            "detect_ms": float(np.median(ms)),
        })
    return rows


def run(world_name: str, frames: int, robots: int, seed: int) -> dict:
    cv2.setNumThreads(1)  # one core: the number a Raspberry Pi-class tracker host can count on
    world = load_world(world_name)
    rows = [row for name in CAMERAS for row in bench_camera(world, name, frames, robots, seed)]
    return {
        "world": world.name, "image": "1280x960", "marker_m": 0.127, "dictionary": "DICT_4X4_50",
        "opencv": cv2.__version__, "machine": platform.processor() or platform.machine(), "threads": 1,
        "rows": rows,
    }


def print_table(result: dict) -> None:
    print(f"tracker on {result['world']}, {result['image']} frames, {result['marker_m']} m {result['dictionary']} "
          f"markers, OpenCV {result['opencv']}, {result['threads']} thread")
    head = (f"{'camera':<18} {'calibration':<10} {'mm/px':>5} {'pos mm med/p95/max':>20} "
            f"{'heading deg med/p95/max':>24} {'detected':>8} {'ms':>5}")
    print(head)
    print("-" * len(head))
    for r in result["rows"]:
        p, h = r["pos_mm"], r["heading_deg"]
        print(f"{r['camera']:<18} {r['calibration']:<10} {r['mm_per_px']:>5.1f} "
              f"{p['median']:>6.2f} {p['p95']:>6.2f} {p['max']:>6.2f} "
              f"{h['median']:>7.2f} {h['p95']:>7.2f} {h['max']:>8.2f} "
              f"{r['detected']:>8.1%} {r['detect_ms']:>5.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="testbed3")
    ap.add_argument("--frames", type=int, default=40, help="frames per camera")
    ap.add_argument("--robots", type=int, default=10, help="robots per frame (marker ids 0..N-1, N <= 46)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json-out", type=Path, default=Path("runs/tracker/bench.json"))
    ap.add_argument("--quick", action="store_true", help="5 frames per camera")
    args = ap.parse_args()
    if not 1 <= args.robots <= 46:
        ap.error("--robots must be 1..46 (ids 46-49 are the reference markers)")
    result = run(args.world, 5 if args.quick else args.frames, args.robots, args.seed)
    print_table(result)
    args.json_out.parent.mkdir(parents=True, exist_ok=True)
    args.json_out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.json_out}")


if __name__ == "__main__":
    main()
