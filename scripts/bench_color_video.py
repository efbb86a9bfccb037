"""Events, not frames: colour webcam videos of real photos through the landmark eyes, per set.

    python scripts/bench_color_video.py [--data DIR] [--sets habul,...] [--gestures 20] [--seed 0]
                                        [--no-tracking] [--loso] [--json-out FILE]

For each set of ../shared/datasets/rgb-hands (4 sets, one person or capture each; its README):
a webcam-shaped video (640x480, 30 frames/s, written as mp4 with OpenCV and read back) of the
set's real photos, each held 0.8-1.5 s with a small slow drift (shift, scale, rotation), hand
shapes outside our vocabulary (the None letters D, I, W, Y) between about two in five gestures
and direct switches from one gesture to the next otherwise (`hsi.vision.training.color_video`).
Every frame goes through the eyes the live operator uses (`make_eyes("live", recognizer=
landmarks)`: the landmark recognizer, tracking the hand from frame to frame unless
`--no-tracking`, and the temporal filter), and the events are counted against the script
(`hsi.vision.training.bench.score`): missed (a gesture without its event), wrong (another
gesture's event while one is shown), extra (a second event, or one during an unknown shape), and
the latency from the gesture's first frame (median, max), in video time.

Targets (issue 23): 0 wrong, at most 1 missed in 20 gestures, latency at most 300 ms.

The shipped landmark classifier was trained on all four sets, so those figures are of seen
people. `--loso` adds leave one set out: for each set a classifier trained on the other three
(`hsi.vision.training.landmark_train.train_model`, its reject rule chosen within those three), then
the same video of the held-out set (needs torch for the training, and the sets' landmark cache,
made once when missing: `load_or_build`).

Prints tables and writes runs/bench_color_video.json. Per-frame times on a shared machine are
noisy: medians.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsi.config import Recognizer  # noqa: E402
from hsi.vision.eyes import LandmarkEyes, make_eyes  # noqa: E402
from hsi.vision.training.bench import score  # noqa: E402
from hsi.vision.training.color_video import FPS, SetPhotos, color_script, play_video, write_color_video  # noqa: E402
from hsi.vision.training.landmark_data import find_rgb_hands  # noqa: E402
from hsi.vision.training.webcam import UNKNOWN, expected  # noqa: E402
from tables import table as _table, write_json  # noqa: E402  (scripts/tables.py)

TARGETS = {"wrong": 0, "missed_per_20": 1, "latency_ms": 300}


def judge(name: str, script, events, ms: list[float]) -> dict:
    s = score(expected(script), events)
    summary = s.summary()
    return {"set": name, "gestures": summary["expected"], "unknown_holds": sum(g == UNKNOWN for g, _ in script),
            "direct_switches": sum(a != UNKNOWN and b != UNKNOWN for (a, _), (b, _) in zip(script, script[1:])),
            "frames": len(ms), "seconds": round(len(ms) / FPS, 1),
            "missed": summary["missed"], "wrong": summary["wrong"], "extra": summary["extra"],
            "latency_median_ms": summary["latency_median_ms"], "latency_max_ms": summary["latency_max_ms"],
            "ms_per_frame_median": round(float(np.median(ms)), 1) if ms else None,
            "events": [[e.gesture, round(e.t, 3)] for e in events], "details": s.details,
            "script": [[g, round(secs, 3)] for g, secs in script]}


def meets(r: dict) -> bool:
    lat = r["latency_max_ms"]
    return (r["wrong"] <= TARGETS["wrong"] and r["missed"] * 20 <= TARGETS["missed_per_20"] * max(1, r["gestures"])
            and lat is not None and lat <= TARGETS["latency_ms"])


def rows_of(results: list[dict]) -> list[list]:
    fmt = lambda v: "-" if v is None else f"{v:.0f}"  # noqa: E731
    return [[r["set"], r["gestures"], r["unknown_holds"], r["direct_switches"], r["missed"], r["wrong"], r["extra"],
             fmt(r["latency_median_ms"]), fmt(r["latency_max_ms"]), r["ms_per_frame_median"],
             "yes" if meets(r) else "NO"] for r in results]


HEAD = ["set", "gestures", "unknown holds", "direct switches", "missed", "wrong", "extra", "latency median ms",
        "latency max ms", "ms/frame (median)", "meets targets"]


def loso_eyes(root: Path, held: str, tracking: bool, cache: Path | None):
    """Eyes whose landmark classifier never saw the set ``held`` (trained on the others)."""
    from hsi.vision.landmarks import load_landmarker
    from hsi.vision.landmarks.recognizer import LandmarkRecognizer
    from hsi.vision.training.landmark_data import load_or_build
    from hsi.vision.training.landmark_train import LandmarkTrainConfig, train_model

    data, _ = load_or_build(root, cache, log=print)
    model = train_model(data.where(data.set != held), LandmarkTrainConfig(), replay=False)
    rec = LandmarkRecognizer(load_landmarker(threads=1, tracking=tracking), model, tracking=tracking)
    return LandmarkEyes(rec, fps=FPS)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None, help="colour photos (default ../shared/datasets/rgb-hands)")
    ap.add_argument("--sets", default=None, help="comma-separated sets (default: every set)")
    ap.add_argument("--gestures", type=int, default=20, help="gestures per video")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-tracking", action="store_true", help="the palm detector on every frame")
    ap.add_argument("--loso", action="store_true", help="also leave one set out (trains a classifier per set: torch)")
    ap.add_argument("--landmarks", type=Path, default=None, help="the sets' landmark cache for --loso (made when missing)")
    ap.add_argument("--keep-videos", type=Path, default=None, help="also keep the videos in this folder")
    ap.add_argument("--json-out", type=Path, default=ROOT / "runs" / "bench_color_video.json")
    a = ap.parse_args(argv)
    root = find_rgb_hands(a.data)
    sets = a.sets.split(",") if a.sets else sorted(p.name for p in root.iterdir() if p.is_dir())
    tracking = not a.no_tracking
    result: dict = {"data": str(root), "fps": FPS, "size": [640, 480], "gestures_per_video": a.gestures, "seed": a.seed,
                    "tracking": tracking, "targets": TARGETS, "cpus": os.cpu_count(), "load_average": os.getloadavg()[0]}
    shipped, loso = [], []
    with tempfile.TemporaryDirectory() as tmp:
        folder = a.keep_videos or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for k, name in enumerate(sets):
            rng = np.random.default_rng((a.seed, k))
            script = color_script(rng, gestures=a.gestures)
            video = write_color_video(SetPhotos.of(root / name), script, rng, folder / f"{name}.mp4")
            eyes = make_eyes("live", recognizer=Recognizer.LANDMARKS, fps=FPS, tracking=tracking)
            result["model"] = str(eyes.classifier.path)
            shipped.append(judge(name, script, *play_video(eyes, video)))
            print(f"{name}: {shipped[-1]['missed']} missed, {shipped[-1]['wrong']} wrong, {shipped[-1]['extra']} extra",
                  flush=True)
            if a.loso:
                loso.append(judge(name, script, *play_video(loso_eyes(root, name, tracking, a.landmarks), video)))
                print(f"{name} (left out): {loso[-1]['missed']} missed, {loso[-1]['wrong']} wrong, "
                      f"{loso[-1]['extra']} extra", flush=True)
    result["shipped"] = shipped
    _table(f"The shipped landmark classifier (trained on all four sets), tracking {'on' if tracking else 'off'}: "
           f"events per video of {a.gestures} gestures", HEAD, rows_of(shipped))
    if loso:
        result["leave_one_set_out"] = loso
        _table("Leave one set out: each set's video through a classifier trained on the other three", HEAD, rows_of(loso))
    for title, rs in (("shipped", shipped), ("leave one set out", loso)):
        for r in rs:
            for d in r["details"]:
                print(f"  {title}, {r['set']}: {d}")
    write_json(a.json_out, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
