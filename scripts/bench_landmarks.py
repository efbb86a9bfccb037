"""Hand landmarks (`hsi.vision.landmarks`): time per 640x480 frame and detection rate on rgb-hands.

    python scripts/bench_landmarks.py [--compare DIR] [--tflite DIR] [--every 2] [--repeats 40]
                                      [--sections latency rates fill empty] [--data ../shared/datasets/rgb-hands]
                                      [--json-out runs/bench_landmarks.json]

Latency, one thread per model, on rgb-hands photos (640x480), the pipelines interleaved call by
call so that a busy machine slows each alike; median and p90 in ms of wall-clock time, and the
median of the process's CPU time per call ("cpu": both runtimes compute on the calling thread
with one thread, so on a machine shared with other jobs it is the better estimate of what the
call costs on a quiet one):
- "photo": a photo read from scratch (`tracking=False`): detector, landmark model, refinement
  (and the retry where the first look finds nothing);
- "detect": a tracking landmarker's frame when it has no hand to track (`reset()` before each):
  detector and landmark model, no refinement: what a frame costs when the detector runs;
- "track": the same photo shifted 2 px per frame with `tracking=True`: after the first frame
  only the landmark model runs (the bench checks that the detector ran once);
- "model": each network's `run` alone on a real input.
The shipped pair (lite, onnxruntime) always; with `--compare DIR`, a folder holding all four
ONNX files (`convert_hand_models.py --out DIR --models palm_detection_lite palm_detection_full
hand_landmark_lite hand_landmark_full`), the full models too; with `--tflite DIR` (the
`.tflite` files as in the wheel's `mediapipe/modules/`, found anywhere under DIR) and
`ai_edge_litert` importable (run this script with the conversion environment's python), the
same pipelines on LiteRT's interpreter.

Detection rate per set, photo mode, every `--every`-th photo: a hand found in the colour photo,
and in the same photo made greyscale, by the shipped configuration; "no retry" counts the finds
that needed no zoom-out retry (what `retry_border=0` would give). Then the alternatives the
defaults were chosen against, on the same photos: the detector's threshold at MediaPipe's 0.5,
greyscale contrast normalisation (global equalisation, CLAHE), no refinement, and the full
models (with `--compare`; then also how far the lite landmark model's points lie from the full
one's on the same crops). "grey = colour" is the share of greyscale finds whose points lie
within 0.15 palm lengths (median over the 21) of the colour photo's.

Hands that fill the frame ("fill"): each photo zoomed until the hand its colour version shows
fills a 640x480 frame (`tests/vision/landmarks/hands.fill_frame`), found with and without the
zoom-out retry. False hands ("empty"): the side of each photo that the hand leaves free
(`hands.hand_free`: a face, a room), colour and greyscale, at detector thresholds 0.3 and 0.5.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import onnxruntime

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from convert_hand_models import MODELS  # noqa: E402

from hsi.sources import read_image  # noqa: E402
from hsi.vision.landmarks import HandLandmarker, load_landmarker  # noqa: E402
from hsi.vision.landmarks.config import LandmarkerConfig, PalmConfig  # noqa: E402
from hsi.vision.landmarks.hand_model import HandModel  # noqa: E402
from hsi.vision.landmarks.image import model_rgb  # noqa: E402
from hsi.vision.landmarks.models import HANDS_DIR  # noqa: E402
from hsi.vision.landmarks.palm import PalmDetector  # noqa: E402
from hsi.vision.landmarks.roi import landmarks_roi  # noqa: E402
from tests.vision.landmarks.hands import fill_frame, hand_free  # noqa: E402  (the tests' frames)
from tables import table as _table  # noqa: E402  (scripts/tables.py)

SETS = ("thanakrit", "hands4all", "hawkcodesz", "habul")


class LiteSession:
    """A `.tflite` file on LiteRT's interpreter behind the two calls the pipeline makes of an
    onnxruntime session (`get_inputs`, `run` by output name; names as the converter gives them)."""

    def __init__(self, path: Path, outputs: tuple[str, ...]) -> None:
        from ai_edge_litert.interpreter import Interpreter

        self.it = Interpreter(model_path=str(path), num_threads=1)
        self.it.allocate_tensors()
        self.index = {name: d["index"] for name, d in zip(outputs, self.it.get_output_details())}
        d = self.it.get_input_details()[0]
        self._input = SimpleNamespace(name="image", shape=[int(v) for v in d["shape"]], index=d["index"])

    def get_inputs(self):
        return [self._input]

    def run(self, names, feeds):
        self.it.set_tensor(self._input.index, feeds["image"])
        self.it.invoke()
        return [self.it.get_tensor(self.index[n]) for n in names]


def litert_landmarker(tflite_dir: Path, palm: str, hand: str, tracking: bool) -> HandLandmarker:
    cfg = LandmarkerConfig()
    find = lambda name: next(tflite_dir.rglob(f"{name}.tflite"))  # noqa: E731
    return HandLandmarker(PalmDetector(LiteSession(find(palm), MODELS[palm][1]), cfg.palm),
                          HandModel(LiteSession(find(hand), MODELS[hand][1]), cfg.landmark_size, cfg.z_scale),
                          cfg, tracking)


def pipelines(compare: Path | None, tflite: Path | None, tracking: bool) -> dict[str, HandLandmarker]:
    """name -> landmarker, for every pipeline this run can measure."""
    out = {"lite+lite onnxruntime (shipped)": load_landmarker(1, tracking)}
    pairs = [("lite", "lite"), ("full", "full"), ("lite", "full")]
    if compare:
        for p, h in pairs[1:]:
            out[f"{p}+{h} onnxruntime"] = load_landmarker(1, tracking, palm_model=compare / f"palm_detection_{p}.onnx",
                                                          hand_model=compare / f"hand_landmark_{h}.onnx")
    if tflite:
        for p, h in pairs:
            out[f"{p}+{h} litert"] = litert_landmarker(tflite, f"palm_detection_{p}", f"hand_landmark_{h}", tracking)
    return out


class Timer:
    """Wall-clock and CPU time of each timed call."""

    def __init__(self) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []

    def __call__(self, fn, *args):
        w, c = time.perf_counter(), time.process_time()
        fn(*args)
        self.cpu.append(time.process_time() - c)
        self.wall.append(time.perf_counter() - w)

    def ms(self) -> dict[str, float]:
        return {"median": round(1000 * float(np.median(self.wall)), 2),
                "p90": round(1000 * float(np.percentile(self.wall, 90)), 2),
                "cpu": round(1000 * float(np.median(self.cpu)), 2)}


def latency(frames: list[np.ndarray], compare: Path | None, tflite: Path | None, repeats: int) -> dict:
    """Per pipeline: photo, detect and track times (see the module docstring)."""
    photo = pipelines(compare, tflite, tracking=False)
    track = pipelines(compare, tflite, tracking=True)
    t_photo = {k: Timer() for k in photo}
    t_detect = {k: Timer() for k in photo}
    t_track = {k: Timer() for k in track}
    for i in range(repeats):
        frame = frames[i % len(frames)]
        for name in photo:
            t_photo[name](photo[name].find, frame)
            track[name].reset()
            t_detect[name](track[name].find, frame)
    for lm in track.values():
        lm.reset()
    runs_before = {k: lm.stats.detector_runs for k, lm in track.items()}
    seq = [cv2.warpAffine(frames[0], np.float32([[1, 0, 2 * k], [0, 1, k]]), (640, 480),
                          borderMode=cv2.BORDER_REPLICATE) for k in range(repeats + 1)]
    for name, lm in track.items():
        lm.find(seq[0])  # the one detection
    for frame in seq[1:]:
        for name, lm in track.items():
            t_track[name](lm.find, frame)
    result = {}
    for name in photo:
        runs = track[name].stats.detector_runs - runs_before[name]
        result[name] = {"photo": t_photo[name].ms(), "detect": t_detect[name].ms(), "track": t_track[name].ms(),
                        "track_detector_runs": runs}
    return result


def model_latency(frame: np.ndarray, compare: Path | None, tflite: Path | None, repeats: int) -> dict:
    """Each network's run alone, on the detector's letterboxed photo / a 224x224 crop of it."""
    from hsi.vision.onnx_session import open_session

    x = {"palm": cv2.resize(frame, (192, 192)).astype(np.float32)[None] / 255,
         "hand": cv2.resize(frame, (224, 224)).astype(np.float32)[None] / 255}
    sessions = {}
    for name in MODELS:
        path = HANDS_DIR / f"{name}.onnx"
        path = path if path.is_file() else (compare / f"{name}.onnx" if compare else None)
        if path and path.is_file():
            sessions[f"{name} onnxruntime"] = (open_session(path, 1), MODELS[name][1], name.split("_")[0])
        if tflite:
            sessions[f"{name} litert"] = (LiteSession(next(tflite.rglob(f"{name}.tflite")), MODELS[name][1]),
                                          MODELS[name][1], name.split("_")[0])
    times = {k: Timer() for k in sessions}
    for _ in range(repeats):
        for k, (s, outputs, kind) in sessions.items():
            times[k](s.run, list(outputs), {"image": x[kind]})
    return {k: v.ms() for k, v in times.items()}


def lite_vs_full(frames: list[np.ndarray], compare: Path) -> dict:
    """The two landmark models on the same crop of each photo (the crop the full pair's landmarks
    give): median distance of their 21 points, over the palm length."""
    full = load_landmarker(1, False, palm_model=compare / "palm_detection_full.onnx",
                           hand_model=compare / "hand_landmark_full.onnx")
    lite = load_landmarker(1, False).hand_model
    d = []
    for frame in frames:
        hand = full.find(frame)
        if hand is None:
            continue
        crop = landmarks_roi(hand.points, full.cfg.track_roi)
        rgb = model_rgb(frame)
        a, b = full.hand_model.run(rgb, crop)[0], lite.run(rgb, crop)[0]
        d.append(np.median(np.linalg.norm(a[:, :2] - b[:, :2], axis=1)) / np.linalg.norm(a[0, :2] - a[9, :2]))
    return {"photos": len(d), "median": round(float(np.median(d)), 4), "p90": round(float(np.percentile(d, 90)), 4)}


def photo_pass(lm: HandLandmarker, photos: list[tuple[str, np.ndarray]], grey: bool) -> list[dict]:
    """One find per photo: found, whether a retry was needed, the points."""
    out = []
    for s, img in photos:
        before = lm.stats.retries
        hand = lm.find(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if grey else img)
        out.append({"set": s, "found": hand is not None, "retried": lm.stats.retries > before,
                    "points": None if hand is None else hand.points})
    return out


def rates(rows: list[dict]) -> dict:
    per_set = {}
    for s in SETS:
        mine = [r for r in rows if r["set"] == s]
        per_set[s] = {"found": sum(r["found"] for r in mine), "no_retry": sum(r["found"] and not r["retried"] for r in mine),
                      "photos": len(mine)}
    n = len(rows)
    return {"per_set": per_set, "found": sum(r["found"] for r in rows) / n,
            "no_retry": sum(r["found"] and not r["retried"] for r in rows) / n, "photos": n}


def agreement(colour: list[dict], grey: list[dict]) -> float | None:
    close = []
    for c, g in zip(colour, grey):
        if c["found"] and g["found"]:
            length = np.linalg.norm(c["points"][0, :2] - c["points"][9, :2])
            close.append(np.median(np.linalg.norm(g["points"][:, :2] - c["points"][:, :2], axis=1)) < 0.15 * length)
    return float(np.mean(close)) if close else None


def detection(photos: list[tuple[str, np.ndarray]], compare: Path | None) -> dict:
    variants = {
        "shipped": ({}, True),
        "min_score 0.5 (MediaPipe's)": ({"palm": PalmConfig(min_score=0.5)}, True),
        "grey contrast: equalize": ({"grey_contrast": "equalize"}, False),
        "grey contrast: clahe": ({"grey_contrast": "clahe"}, False),
        "no refinement": ({"refine": False}, True),
    }
    models = {k: {} for k in variants}
    if compare:
        variants["full models"] = ({}, True)
        models["full models"] = {"palm_model": compare / "palm_detection_full.onnx",
                                 "hand_model": compare / "hand_landmark_full.onnx"}
    out = {}
    for name, (cfg, with_colour) in variants.items():
        lm = load_landmarker(1, False, config=LandmarkerConfig(**cfg), **models[name])
        colour = photo_pass(lm, photos, grey=False) if with_colour else None
        if not with_colour:  # contrast normalisation touches greyscale frames only: compare with the shipped colour
            colour = out["shipped"]["_colour_rows"]
        grey = photo_pass(lm, photos, grey=True)
        out[name] = {"colour": rates(colour), "grey": rates(grey), "grey_agrees": agreement(colour, grey),
                     "_colour_rows": colour}
        print(f"  {name}: colour {out[name]['colour']['found']:.3f}, grey {out[name]['grey']['found']:.3f}", flush=True)
    for v in out.values():
        del v["_colour_rows"]
    return out


def filled(photos: list[tuple[str, np.ndarray]]) -> dict:
    """Each photo zoomed until its hand (found by the shipped photo reader) fills the frame: found
    with and without the zoom-out retry, per set."""
    ref, plain = load_landmarker(1, False), load_landmarker(1, False, config=LandmarkerConfig(retry_border=0))
    out = {s: {"photos": 0, "no_retry": 0, "retry": 0} for s in SETS}
    for s, img in photos:
        hand = ref.find(img)
        if hand is None:
            continue
        frame = fill_frame(img, hand.points)
        out[s]["photos"] += 1
        out[s]["no_retry"] += plain.find(frame) is not None
        out[s]["retry"] += ref.find(frame) is not None
    return out


def latency_section(args, timing_frames: list[np.ndarray]) -> dict:
    lat = latency(timing_frames, args.compare, args.tflite, args.repeats)
    show = lambda t: f"{t['median']} / {t['p90']} ({t['cpu']})"  # noqa: E731
    _table("per 640x480 frame, one thread, ms: wall median / p90 (CPU median)",
           ["pipeline", "photo", "detect", "track", "detector runs while tracking"],
           [[k, show(v["photo"]), show(v["detect"]), show(v["track"]), v["track_detector_runs"]] for k, v in lat.items()])
    models = model_latency(timing_frames[0], args.compare, args.tflite, args.repeats)
    _table("one network's run, one thread, ms: wall median / p90 (CPU median)", ["model", "ms"],
           [[k, show(v)] for k, v in models.items()])
    result = {"latency": lat, "models": models, "repeats": args.repeats}
    if args.compare:
        gap = result["lite_vs_full_landmarks"] = lite_vs_full(timing_frames, args.compare)
        print(f"\nlite vs full landmark model on the same crop ({gap['photos']} photos): points differ by "
              f"{gap['median']} palm lengths (median over photos of the median over points; p90 {gap['p90']})")
    return result


def rates_section(args, photos: list[tuple[str, np.ndarray]]) -> dict:
    print(f"\ndetection rates on every {args.every}-th photo ...")
    det = detection(photos[:: args.every], args.compare)
    ship = det["shipped"]
    cell = lambda r, s: f"{r['per_set'][s]['found']}/{r['per_set'][s]['photos']}"  # noqa: E731
    _table("shipped, photo mode: hand found / photos per set", ["set", "colour", "colour, no retry", "grey",
                                                                  "grey, no retry"],
           [[s, cell(ship["colour"], s), ship["colour"]["per_set"][s]["no_retry"], cell(ship["grey"], s),
             ship["grey"]["per_set"][s]["no_retry"]] for s in SETS])
    _table("the alternatives, all sets", ["configuration", "colour", "grey", "grey, no retry", "grey = colour"],
           [[k, f"{v['colour']['found']:.3f}", f"{v['grey']['found']:.3f}", f"{v['grey']['no_retry']:.3f}",
             "-" if v["grey_agrees"] is None else f"{v['grey_agrees']:.3f}"] for k, v in det.items()])
    return {"detection": det, "every": args.every}


def fill_section(args, photos: list[tuple[str, np.ndarray]]) -> dict:
    fill = filled(photos[:: args.every])
    _table("hands that fill the frame (shipped, photo mode): found / photos", ["set", "no retry", "retry"],
           [[s, f"{v['no_retry']}/{v['photos']}", f"{v['retry']}/{v['photos']}"] for s, v in fill.items()])
    return {"fill_frame": fill, "every": args.every}


def empty_section(args, photos: list[tuple[str, np.ndarray]]) -> dict:
    """False hands: the photos' hand-free sides (`hands.hand_free`), colour and greyscale, at the
    shipped detector threshold and at MediaPipe's."""
    ref = load_landmarker(1, False)
    frames = [e for _, img in photos[:: args.every] if (h := ref.find(img)) and (e := hand_free(img, h.points)) is not None]
    out = {}
    for score in (0.3, 0.5):
        lm = load_landmarker(1, False, config=LandmarkerConfig(palm=PalmConfig(min_score=score)))
        out[str(score)] = {"frames": len(frames), "colour": sum(lm.find(f) is not None for f in frames),
                           "grey": sum(lm.find(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)) is not None for f in frames)}
    _table("hands found where there is none (the photos' hand-free sides)", ["detector threshold", "colour", "grey"],
           [[k, f"{v['colour']}/{v['frames']}", f"{v['grey']}/{v['frames']}"] for k, v in out.items()])
    return {"empty": out}


SECTIONS = {"latency": latency_section, "rates": rates_section, "fill": fill_section, "empty": empty_section}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "datasets" / "rgb-hands")
    ap.add_argument("--compare", type=Path, help="folder with all four ONNX files (full and lite)")
    ap.add_argument("--tflite", type=Path, help="folder with the four .tflite files (LiteRT rows)")
    ap.add_argument("--every", type=int, default=2, help="every n-th photo for the detection rates")
    ap.add_argument("--repeats", type=int, default=40, help="timed calls per pipeline and mode")
    ap.add_argument("--sections", nargs="+", choices=sorted(SECTIONS), default=list(SECTIONS))
    ap.add_argument("--json-out", type=Path, default=ROOT / "runs" / "bench_landmarks.json")
    args = ap.parse_args()
    if args.tflite:
        try:
            import ai_edge_litert  # noqa: F401
        except ImportError:
            sys.exit("error: --tflite needs ai_edge_litert (run with the conversion environment's python)")
    files = sorted(args.data.glob("*/*/*.jpg"))
    if not files:
        sys.exit(f"error: no photos under {args.data}/<set>/<label>/*.jpg")
    photos = [(f.relative_to(args.data).parts[0], read_image(f)) for f in files]
    timing_frames = [img for _, img in photos[:: max(1, len(photos) // 40)]]
    result = {"machine": platform.processor() or platform.machine(), "onnxruntime": onnxruntime.__version__,
              "cores": os.cpu_count()}
    for name in args.sections:
        result.update(SECTIONS[name](args, timing_frames if name == "latency" else photos))
    load = os.getloadavg()[0]
    print(f"\nload average (1 min) {load:.1f} on {os.cpu_count()} cores: wall times count the waits for a core")
    result["load_average"] = round(load, 2)
    args.json_out.parent.mkdir(parents=True, exist_ok=True)
    args.json_out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.json_out}")


if __name__ == "__main__":
    main()
