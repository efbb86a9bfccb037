"""The classifier on onnxruntime, for a robot's own process (a Raspberry Pi): no torch anywhere.

    clf = OnnxGestureClassifier.load("weights/gesture_squeezenet.onnx")   # one CPU thread
    p = clf.predict(frame)                  # the same Prediction as GestureClassifier's
    clf.probabilities(frames)               # (B, 7), columns in hsi.GESTURES order

Same surface as `hsi.vision.classifier.GestureClassifier` where the eyes and the CLI use it
(`predict`, `predict_batch`, `probabilities`, `analyse`, `inputs`, `input_size`,
`preprocess_cfg`, `reject`, `path`), the same pipeline before the network and the same reject
rule after it (`hsi.vision.prediction`). Only the network differs: an ONNX graph written by
`hsi export` (`hsi.vision.onnx_export`), fp32 or int8.

The file carries what the torch weights file carries, as ONNX `metadata_props` (strings; read
here through onnxruntime's `custom_metadata_map`, so the robot needs no `onnx` package):

| key | value |
|---|---|
| `hsi_format` | `hsi-gesture-onnx/1` |
| `labels` | JSON list, must equal `hsi.GESTURES` (the logits' column order) |
| `input_size` | model input side S in px: input `x` is (B, 1, S, S) float32 in [0, 1], output `logits` (B, 7) |
| `preprocess`, `reject` | JSON of the `PreprocessConfig` and `RejectConfig` the weights were trained with |
| `source_sha256`, `source_name` | the `.pt` file it was exported from |
| `quantization` | `none`, or how the int8 copy was made |
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from hsi import GESTURES
from hsi.vision.config import PreprocessConfig, RejectConfig
from hsi.vision.onnx_session import open_session
from hsi.vision.prediction import Classifies, batch_inputs, softmax
from hsi.vision.preprocess import HandGeometry
from hsi.vision.weights_path import DEFAULT_ONNX

FORMAT = "hsi-gesture-onnx/1"
INPUT, OUTPUT = "x", "logits"

def _config(cls, text: str):
    """A config from its JSON metadata (lists back to tuples, as `hsi.vision.weights` does)."""
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in json.loads(text).items()})


def read_metadata(path: Path, meta: dict[str, str]) -> tuple[int, PreprocessConfig, RejectConfig]:
    """(input size, preprocessing config, reject rule) from an hsi ONNX file's metadata; a
    one-line `ValueError` for a foreign or inconsistent file."""
    if meta.get("hsi_format") != FORMAT:
        raise ValueError(f"{path}: not an hsi gesture ONNX model (no '{FORMAT}' metadata); "
                         "export one with `hsi export`")
    try:
        labels = json.loads(meta["labels"])
        size = int(meta["input_size"])
        pre, rej = _config(PreprocessConfig, meta["preprocess"]), _config(RejectConfig, meta["reject"])
    except (KeyError, ValueError, TypeError) as e:
        raise ValueError(f"{path}: broken hsi metadata ({type(e).__name__}: {str(e).splitlines()[0][:120]})") from None
    if tuple(labels) != GESTURES:
        raise ValueError(f"{path}: labels {labels} differ from hsi.GESTURES {GESTURES}")
    return size, pre, rej


class OnnxGestureClassifier(Classifies):
    """An exported SqueezeNet on onnxruntime behind the shared silhouette pipeline and the reject rule."""

    def __init__(self, session, input_size: int, preprocess_cfg: PreprocessConfig = PreprocessConfig(),
                 path: Path | None = None, reject: RejectConfig = RejectConfig(),
                 metadata: dict[str, str] | None = None) -> None:
        self.session = session
        self._size = input_size
        self.preprocess_cfg = preprocess_cfg
        self.path = path
        self.reject = reject
        self.metadata = dict(metadata or {})

    @classmethod
    def load(cls, path: str | Path | None = None, *, threads: int | None = 1,
             reject: RejectConfig | None = None) -> OnnxGestureClassifier:
        """Load an `hsi export` file (default: weights/gesture_squeezenet.onnx) on `threads`
        onnxruntime threads (one: the robot's other work keeps its core; None counts as one).
        `ValueError` with one line on a missing, unreadable or foreign file."""
        p = Path(path) if path is not None else DEFAULT_ONNX
        session = open_session(p, threads or 1)
        meta = dict(session.get_modelmeta().custom_metadata_map)
        size, pre, rej = read_metadata(p, meta)
        inputs, outputs = session.get_inputs(), session.get_outputs()
        shape = list(inputs[0].shape) if len(inputs) == 1 else []
        if (len(inputs) != 1 or inputs[0].name != INPUT or shape[1:] != [1, size, size]
                or [o.name for o in outputs] != [OUTPUT]):
            raise ValueError(f"{p}: expected one input '{INPUT}' (B, 1, {size}, {size}) and one output '{OUTPUT}', "
                             f"got {[(i.name, i.shape) for i in inputs]} -> {[o.name for o in outputs]}")
        return cls(session, size, pre, p, reject or rej, meta)

    @property
    def input_size(self) -> int:
        return self._size

    def analyse(self, frames: Sequence[np.ndarray]) -> tuple[np.ndarray, list[HandGeometry]]:
        """Frames -> ((B, 1, S, S) model input, what the pipeline found in each)."""
        return batch_inputs(frames, self.input_size, self.preprocess_cfg)

    def inputs(self, frames: Sequence[np.ndarray]) -> np.ndarray:
        """Frames -> (B, 1, S, S) float32 model input through the shared pipeline."""
        return self.analyse(frames)[0]

    def logits(self, x: np.ndarray) -> np.ndarray:
        """(B, 1, S, S) float32 model input -> (B, 7) logits."""
        return self.session.run([OUTPUT], {INPUT: np.ascontiguousarray(x, np.float32)})[0]

    def _probs(self, x: np.ndarray) -> np.ndarray:
        return softmax(self.logits(x))
