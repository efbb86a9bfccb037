"""Torch weights -> ONNX for onnxruntime (`hsi export`): fp32, and optionally an int8 copy.

    export_onnx("weights/gesture_squeezenet.pt", "weights/gesture_squeezenet.onnx", int8=True)
    # -> gesture_squeezenet.onnx (fp32) and gesture_squeezenet.int8.onnx, each checked against torch

The graph is the BN-fused SqueezeNet of the weights file: input `x` (B, 1, S, S) float32 in [0, 1]
(B dynamic), output `logits` (B, 7); the softmax stays outside (`hsi.vision.prediction.softmax`),
so int8 never quantises the probabilities the reject rule reads. Labels, input size,
preprocessing and reject configs go into the file's `metadata_props` (table in
`hsi.vision.onnx_classifier`): one file is all a robot needs.

Exporter: `torch.onnx.export(..., dynamo=False)`, the TorchScript exporter, opset 17 (ONNX 1.12,
2022: every onnxruntime of recent years runs it; the model is convolutions, ReLU, max-pool, concat
and a mean, nothing that needs a newer opset). The torch.export-based exporter, torch's default
since 2.9, needs `onnxscript` besides (../shared/docs/platform-notes.md: the same outputs, within
4e-7); the legacy one needs only torch and `onnx`, and warns that it is deprecated (silenced
here). When it goes away, `dynamo=True` with `onnxscript` is the replacement.

int8: static quantisation (`onnxruntime.quantization.quantize_static`), QDQ format, int8 weights
per output channel and uint8 activations whose ranges come from a calibration set of training
frames (MinMax over them). Static, not dynamic: dynamic quantisation computes activation ranges
at run time and, for convolutions, runs ConvInteger with float re-scaling between layers, which
is slower than fp32 on this model (measured by `scripts/bench_onnx.py`); a fixed range per
activation, learnt from frames the model trained on, lets every conv run in int8. Calibration
frames are the people's training splits (`hsi.vision.training.people`), never the held-out ones.
"""

from __future__ import annotations

import json
import tempfile
import warnings
from pathlib import Path
from typing import Sequence

import numpy as np
import onnx
import torch
from onnxruntime.quantization import CalibrationDataReader, CalibrationMethod, QuantFormat, QuantType, quantize_static
from onnxruntime.quantization.shape_inference import quant_pre_process

from hsi import GESTURES
from hsi.vision.onnx_classifier import FORMAT, INPUT, OUTPUT, OnnxGestureClassifier
from hsi.vision.prediction import batch_inputs
from hsi.vision.weights import load_weights, sha256
from hsi.vision.weights_path import default_weights_path

OPSET = 17
CHECK_TOLERANCE = 1e-3  # largest |logit| difference from torch an fp32 export may show (measured: ~1e-6)


def int8_path(out: str | Path) -> Path:
    """Where the int8 copy of `out` goes: NAME.onnx -> NAME.int8.onnx."""
    out = Path(out)
    return out.with_name(out.name.removesuffix(".onnx") + ".int8.onnx")


def set_metadata(path: Path, props: dict[str, str]) -> None:
    """Replace the file's `metadata_props` with `props` (strings), in place."""
    model = onnx.load(str(path))
    del model.metadata_props[:]
    for k, v in props.items():
        model.metadata_props.add(key=k, value=v)
    onnx.save(model, str(path))


def calibration_frames(per_class: int = 12, data_dir: str | Path | None = None,
                       other_dir: str | Path | None = None) -> list[np.ndarray]:
    """Training frames for int8 calibration: `per_class` frames of each class of each person on
    this machine (evenly spaced through their training split), plus four empty frames. One-line
    `ValueError` when no dataset is there."""
    from hsi.sources import read_image
    from hsi.vision.training.people import available_sets

    frames: list[np.ndarray] = [np.zeros((480, 640), np.uint8)] * 4  # no hand: the input is all zeros
    for ps in available_sets(data_dir, other_dir):
        for g in GESTURES:
            cls = [s for s in ps.split.train if s.label == g]
            if cls:
                idx = np.linspace(0, len(cls) - 1, min(per_class, len(cls))).round().astype(int)
                frames += [read_image(cls[i].path) for i in idx]
    return frames


class _Batches(CalibrationDataReader):
    """Calibration inputs for `quantize_static`: (N, 1, S, S), 16 at a time."""

    def __init__(self, x: np.ndarray, batch: int = 16) -> None:
        self._it = iter([{INPUT: x[i : i + batch]} for i in range(0, len(x), batch)])

    def get_next(self):
        return next(self._it, None)


def quantize_int8(fp32: Path, out: Path, calibration: np.ndarray) -> Path:
    """Static int8 (QDQ, per-channel int8 weights, uint8 activations, MinMax) of the fp32 file."""
    reader = _Batches(calibration)
    with tempfile.TemporaryDirectory(prefix="hsi-int8-") as d:
        pre = Path(d) / "pre.onnx"
        quant_pre_process(str(fp32), str(pre), skip_symbolic_shape=True)  # shapes + folding, as advised
        quantize_static(str(pre), str(out), reader, quant_format=QuantFormat.QDQ, per_channel=True,
                        activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                        calibrate_method=CalibrationMethod.MinMax)
    return out


def _torch_logits(model, x: np.ndarray) -> np.ndarray:
    with torch.inference_mode():
        return model(torch.from_numpy(x)).numpy()


def export_onnx(weights: str | Path | None = None, out: str | Path | None = None, *, int8: bool = False,
                calibration: Sequence[np.ndarray] | None = None, opset: int = OPSET) -> dict:
    """Export `weights` (default: $HSI_WEIGHTS or the shipped `.pt`) to `out` (default: the
    weights file's path with `.onnx`: the shipped weights give weights/gesture_squeezenet.onnx);
    with `int8`, also its int8 copy at `int8_path(out)`, calibrated on `calibration` frames
    (default: `calibration_frames()`). Each file is loaded back with onnxruntime and compared with
    torch on the calibration frames (or, without int8, on 16 seeded random masks); the fp32 one
    must match within `CHECK_TOLERANCE`. Returns a summary (paths, sizes, sha256, differences).
    One-line `ValueError` on a bad weights file, `OSError` on an unwritable `out`."""
    src = Path(weights) if weights is not None else default_weights_path()
    model, pre, rej = load_weights(src)
    size = model.cfg.input_size
    out = Path(out) if out is not None else src.with_suffix(".onnx")
    out.parent.mkdir(parents=True, exist_ok=True)
    props = {"hsi_format": FORMAT, "labels": json.dumps(list(GESTURES)), "input_size": str(size),
             "preprocess": pre.model_dump_json(), "reject": rej.model_dump_json(),
             "source_name": src.name, "source_sha256": sha256(src), "opset": str(opset)}

    dummy = torch.zeros(1, 1, size, size)
    with warnings.catch_warnings():  # the TorchScript exporter's deprecation notice (module docstring)
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(model.eval(), (dummy,), str(out), dynamo=False, opset_version=opset,
                          input_names=[INPUT], output_names=[OUTPUT],
                          dynamic_axes={INPUT: {0: "batch"}, OUTPUT: {0: "batch"}})
    set_metadata(out, props | {"quantization": "none"})

    if int8:
        frames = list(calibration) if calibration is not None else calibration_frames()
        check = batch_inputs(frames, size, pre)[0]
    else:
        rng = np.random.default_rng(0)
        check = (rng.random((16, 1, size, size)) > 0.5).astype(np.float32)
    ref = _torch_logits(model, check)
    files = {"fp32": out}
    if int8:
        files["int8"] = quantize_int8(out, int8_path(out), check)
        set_metadata(files["int8"], props | {"quantization": "int8 static QDQ: per-channel int8 weights, uint8 "
                                             f"activations, MinMax over {len(check)} training frames"})
    summary: dict = {"weights": str(src), "opset": opset, "input_size": size, "check_frames": len(check)}
    for kind, path in files.items():
        clf = OnnxGestureClassifier.load(path)
        got = clf.logits(check)
        diff = float(np.abs(got - ref).max())
        if kind == "fp32" and not diff <= CHECK_TOLERANCE:
            raise ValueError(f"{path}: ONNX logits differ from torch's by {diff:.2g} (> {CHECK_TOLERANCE}); "
                             "the export is wrong")
        summary[kind] = {"path": str(path), "bytes": path.stat().st_size, "sha256": sha256(path),
                         "max_abs_logit_diff": diff,
                         "same_label_share": float(np.mean(got.argmax(1) == ref.argmax(1)))}
    return summary
