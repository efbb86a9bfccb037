"""MediaPipe's hand models, from the mediapipe 0.10.21 wheel to weights/hands/*.onnx, checked.

    /work/venvs/convert/bin/python scripts/convert_hand_models.py [--wheel FILE] [--out weights/hands]
        [--models palm_detection_lite hand_landmark_lite] [--frames 24] [--data ../shared/datasets/rgb-hands]

Run it in a separate conversion environment, never the project's: it needs tensorflow-cpu,
tf2onnx, onnx, ai-edge-litert, onnxruntime, opencv-python-headless, numpy and pydantic

    python3 -m venv /work/venvs/convert
    /work/venvs/convert/bin/pip install tensorflow-cpu tf2onnx ai-edge-litert onnxruntime opencv-python-headless pydantic

1. The wheel: `--wheel`, else `pip download mediapipe==0.10.21 --no-deps --only-binary=:all:` for
   CPython 3.11 on manylinux_2_28_x86_64 (the models are the same in every wheel of a release;
   pinning one makes its sha256 reproducible). Current mediapipe wheels ship no hand models.
2. The `.tflite` files under `mediapipe/modules/` and the wheel's LICENSE, taken out of it.
3. `tf2onnx --tflite`, opset 17; the weights that are fp16 in the `.tflite` file (all of them
   in these models) stored as fp16 in the ONNX file too, cast to fp32 when onnxruntime loads it
   (half the size, the same numbers); the input renamed `image`, the outputs `boxes`/`scores` (palm
   detector) and `landmarks`/`presence`/`handedness`/`world_landmarks` (landmark model), the
   names `hsi.vision.landmarks` reads; provenance in the ONNX metadata.
4. The check: both files, `.tflite` on LiteRT's interpreter and `.onnx` on onnxruntime, on the
   same real inputs from rgb-hands (`--frames` photos spread over the sets: the letterboxed
   photo for the detector; for the landmark model the crop `hsi.vision.landmarks` takes around
   the detector's best palm in that photo), printing the largest difference of every output. It
   fails (exit 1) when any exceeds its tolerance.
5. weights/hands/: the `.onnx` files, `manifest.json` (per file: source path in the wheel,
   sha256 of both, size, the check's differences) and `NOTICE` (provenance and licence).
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsi.sources import read_image  # noqa: E402
from hsi.vision.landmarks import hand_model as hand_io  # noqa: E402
from hsi.vision.landmarks import palm as palm_io  # noqa: E402
from hsi.vision.landmarks.anchors import ssd_anchors  # noqa: E402
from hsi.vision.landmarks.config import LandmarkerConfig  # noqa: E402
from hsi.vision.landmarks.image import model_rgb  # noqa: E402
from hsi.vision.landmarks.roi import palm_roi  # noqa: E402
from hsi.vision.landmarks.square import RotatedSquare  # noqa: E402

VERSION = "0.10.21"
WHEEL_PLATFORM, WHEEL_PYTHON = "manylinux_2_28_x86_64", "3.11"
LICENSE_MEMBER = f"mediapipe-{VERSION}.dist-info/LICENSE"
MODELS = {  # name -> (path inside the wheel, its outputs' new names in tflite's order)
    "palm_detection_lite": ("mediapipe/modules/palm_detection/palm_detection_lite.tflite", palm_io.OUTPUTS),
    "palm_detection_full": ("mediapipe/modules/palm_detection/palm_detection_full.tflite", palm_io.OUTPUTS),
    "hand_landmark_lite": ("mediapipe/modules/hand_landmark/hand_landmark_lite.tflite",
                           hand_io.OUTPUTS + ("world_landmarks",)),
    "hand_landmark_full": ("mediapipe/modules/hand_landmark/hand_landmark_full.tflite",
                           hand_io.OUTPUTS + ("world_landmarks",)),
}
# largest allowed |onnx - tflite| per output: input px for boxes/landmarks (of 192 / 224), raw
# logits for scores, probabilities for presence/handedness, metres for world landmarks
TOLERANCE = {"boxes": 0.01, "scores": 0.01, "landmarks": 0.01, "presence": 1e-4, "handedness": 1e-4,
             "world_landmarks": 1e-4}
OPSET = 17
FORMAT = "hsi-hand-onnx/1"


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def download_wheel(into: Path) -> Path:
    subprocess.run([sys.executable, "-m", "pip", "download", f"mediapipe=={VERSION}", "--no-deps",
                    "--only-binary=:all:", "--platform", WHEEL_PLATFORM, "--python-version", WHEEL_PYTHON,
                    "--disable-pip-version-check", "-d", str(into)], check=True)
    return next(into.glob(f"mediapipe-{VERSION}-*.whl"))


def extract(wheel: Path, members: list[str], into: Path) -> dict[str, Path]:
    with zipfile.ZipFile(wheel) as z:
        return {m: Path(z.extract(m, into)) for m in members}


def store_fp16(model) -> int:
    """Every fp32 weight that fp16 holds exactly, stored as fp16 and cast back to fp32 on load
    (onnxruntime folds the casts when it opens the file): the `.tflite` files keep their weights
    in fp16 and tf2onnx writes them out as fp32, doubling the size for nothing. Returns how many
    weights were stored so; the arithmetic is unchanged (the check below compares outputs)."""
    from onnx import TensorProto, helper, numpy_helper

    casts = []
    for init in model.graph.initializer:
        if init.data_type != TensorProto.FLOAT:
            continue
        w = numpy_helper.to_array(init)
        half = w.astype(np.float16)
        if w.size < 64 or not np.array_equal(half.astype(np.float32), w):
            continue
        name = init.name
        init.CopyFrom(numpy_helper.from_array(half, f"{name}_fp16"))
        casts.append(helper.make_node("Cast", [f"{name}_fp16"], [name], to=TensorProto.FLOAT, name=f"{name}_cast"))
    nodes = casts + list(model.graph.node)  # the casts before every use: topological order holds
    del model.graph.node[:]
    model.graph.node.extend(nodes)
    return len(casts)


def convert(tflite: Path, out: Path, outputs: tuple[str, ...], meta: dict[str, str]) -> None:
    """tf2onnx's conversion, exact fp16 weight storage, then our input/output names and metadata."""
    import onnx
    import tf2onnx

    model, _ = tf2onnx.convert.from_tflite(str(tflite), opset=OPSET)
    print(f"  {store_fp16(model)} weight tensors stored as fp16 (exactly)")
    graph = model.graph
    renames = {graph.input[0].name: palm_io.INPUT}
    renames.update({o.name: new for o, new in zip(graph.output, outputs)})
    for node in graph.node:
        node.input[:] = [renames.get(n, n) for n in node.input]
        node.output[:] = [renames.get(n, n) for n in node.output]
    for value in [*graph.input, *graph.output]:
        value.name = renames.get(value.name, value.name)
    del model.metadata_props[:]
    for k, v in meta.items():
        model.metadata_props.add(key=k, value=v)
    onnx.checker.check_model(model)
    onnx.save(model, str(out))


def sample_frames(data: Path, n: int) -> list[Path]:
    files = sorted(Path(p) for p in glob.glob(str(data / "*" / "*" / "*.jpg")))
    if not files:
        sys.exit(f"error: no photos under {data}/*/*/*.jpg (point --data at rgb-hands)")
    return [files[i] for i in np.linspace(0, len(files) - 1, n).astype(int)]


class Pair:
    """One model on both runtimes, output by output in the ONNX names."""

    def __init__(self, tflite: Path, onnx_path: Path, outputs: tuple[str, ...]) -> None:
        import onnxruntime as ort
        from ai_edge_litert.interpreter import Interpreter

        self.lite = Interpreter(model_path=str(tflite), num_threads=1)
        self.lite.allocate_tensors()
        self.outputs = outputs
        self.ort = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])

    def run(self, x: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        self.lite.set_tensor(self.lite.get_input_details()[0]["index"], x[None])
        self.lite.invoke()
        lite = {name: self.lite.get_tensor(d["index"]) for name, d in zip(self.outputs, self.lite.get_output_details())}
        return lite, dict(zip(self.outputs, self.ort.run(list(self.outputs), {palm_io.INPUT: x[None]})))


def check(converted: dict[str, tuple[Path, Path]], frames: list[Path]) -> dict[str, dict[str, float]]:
    """Max |onnx - tflite| per model and output over the frames (see the module docstring)."""
    cfg = LandmarkerConfig()
    pairs = {name: Pair(t, o, MODELS[name][1]) for name, (t, o) in converted.items()}
    diffs = {name: {out: 0.0 for out in pair.outputs} for name, pair in pairs.items()}
    detectors = [n for n in pairs if n.startswith("palm")]
    anchors = ssd_anchors(cfg.palm.anchors)
    for path in frames:
        rgb = model_rgb(read_image(path))
        h, w = rgb.shape[:2]
        palm_in = RotatedSquare.around_frame(w, h).crop(rgb, cfg.palm.anchors.input_size).astype(np.float32) / 255
        crop = RotatedSquare(w / 2, h / 2, min(w, h))  # where no palm is found: the central square
        for name in detectors:
            lite, onnx_out = pairs[name].run(palm_in)
            for k in lite:
                diffs[name][k] = max(diffs[name][k], float(np.abs(lite[k] - onnx_out[k]).max()))
            found = palm_io.palms(lite["boxes"][0], lite["scores"][0, :, 0], anchors, RotatedSquare.around_frame(w, h),
                                  cfg.palm)  # decoded from tflite's own output
            if found and name == detectors[0]:
                crop = palm_roi(found[0], cfg.palm_roi)
        hand_in = crop.crop(rgb, cfg.landmark_size, cv2.BORDER_REPLICATE).astype(np.float32) / 255
        for name in [n for n in pairs if n.startswith("hand")]:
            lite, onnx_out = pairs[name].run(hand_in)
            for k in lite:
                diffs[name][k] = max(diffs[name][k], float(np.abs(lite[k] - onnx_out[k]).max()))
    return diffs


NOTICE = """\
Hand models: MediaPipe's palm detector and hand landmark model, converted to ONNX
=================================================================================

These files were made by Google's MediaPipe authors ("The MediaPipe Authors",
https://github.com/google-ai-edge/mediapipe) and are distributed under the Apache License,
Version 2.0. This project took them, unchanged, from the wheel below and converted them from
TensorFlow Lite to ONNX (tf2onnx {tf2onnx}, opset {opset}), renaming the graph's input and
outputs and adding metadata; the weights and the computation are MediaPipe's.
scripts/convert_hand_models.py does all of it and checks the ONNX outputs against the
.tflite ones.

Source wheel: {wheel}
  sha256: {wheel_sha}
  (pip download mediapipe=={version} --no-deps --only-binary=:all: --platform {platform} --python-version {python})

Files (path inside the wheel -> file here):
{files}

Licence: Apache License 2.0, the text of which is the file LICENSE in this folder (copied
from the wheel's {license_member}, sha256 {license_sha}).
MediaPipe's maintainers state that the models are under the same licence as the code
(google-ai-edge/mediapipe issue #5242).
"""


def write_notice(out: Path, wheel: Path, manifest: dict) -> None:
    import tf2onnx

    files = "\n".join(f"  {m['source']}\n      sha256 {m['source_sha256']}\n"
                      f"  -> {name}.onnx\n      sha256 {m['sha256']}" for name, m in manifest["models"].items())
    (out / "NOTICE").write_text(NOTICE.format(
        tf2onnx=tf2onnx.__version__, opset=OPSET, wheel=wheel.name, wheel_sha=manifest["wheel_sha256"], version=VERSION,
        platform=WHEEL_PLATFORM, python=WHEEL_PYTHON, files=files, license_member=LICENSE_MEMBER,
        license_sha=manifest["license_sha256"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wheel", type=Path, help=f"the mediapipe {VERSION} wheel (default: pip download it)")
    ap.add_argument("--out", type=Path, default=ROOT / "weights" / "hands")
    ap.add_argument("--models", nargs="+", choices=sorted(MODELS), default=["palm_detection_lite", "hand_landmark_lite"])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "datasets" / "rgb-hands")
    ap.add_argument("--frames", type=int, default=24, help="photos the check runs on")
    args = ap.parse_args()
    frames = sample_frames(args.data, args.frames)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        wheel = args.wheel or download_wheel(tmp)
        if not wheel.is_file():
            sys.exit(f"error: wheel not found: {wheel}")
        members = [MODELS[m][0] for m in args.models] + [LICENSE_MEMBER]
        files = extract(wheel, members, tmp / "wheel")
        args.out.mkdir(parents=True, exist_ok=True)
        wheel_sha = sha256(wheel)
        import tf2onnx

        manifest = {"format": FORMAT, "wheel": wheel.name, "wheel_sha256": wheel_sha, "converter": f"tf2onnx {tf2onnx.__version__}",
                    "opset": OPSET, "checked_on": f"{len(frames)} photos of {args.data.name}",
                    "license": "Apache-2.0", "license_sha256": sha256(files[LICENSE_MEMBER]), "models": {}}
        converted = {}
        for name in args.models:
            source, outputs = MODELS[name]
            onnx_path = args.out / f"{name}.onnx"
            print(f"converting {source} -> {onnx_path.relative_to(ROOT) if onnx_path.is_relative_to(ROOT) else onnx_path}")
            convert(files[source], onnx_path, outputs, {
                "hsi_format": FORMAT, "source": f"{wheel.name}:{source}", "source_sha256": sha256(files[source]),
                "authors": "The MediaPipe Authors (Google)", "license": "Apache-2.0"})
            converted[name] = (files[source], onnx_path)
        diffs = check(converted, frames)
        print(f"\nmax |onnx - tflite| over {len(frames)} rgb-hands photos (LiteRT interpreter vs onnxruntime)")
        failed = []
        for name, per_output in diffs.items():
            print(f"  {name}: " + ", ".join(f"{k} {v:.2e}" for k, v in per_output.items()))
            failed += [f"{name}.{k}" for k, v in per_output.items() if v > TOLERANCE[k]]
            source, onnx_path = MODELS[name][0], converted[name][1]
            manifest["models"][name] = {"source": source, "source_sha256": sha256(converted[name][0]),
                                        "sha256": sha256(onnx_path), "bytes": onnx_path.stat().st_size,
                                        "outputs": list(MODELS[name][1]), "max_abs_diff": per_output}
        (args.out / "LICENSE").write_bytes(files[LICENSE_MEMBER].read_bytes())
        (args.out / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
        write_notice(args.out, wheel, manifest)
        if failed:
            sys.exit(f"error: ONNX differs from tflite beyond tolerance in {failed}")
        print(f"\nwrote {len(converted)} models, manifest.json, NOTICE and LICENSE to {args.out}")


if __name__ == "__main__":
    main()
