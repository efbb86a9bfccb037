"""One way to open an ONNX model on onnxruntime's CPU provider, for every model the vision side
runs (the gesture classifier, the hand detector and landmark models): a set number of threads,
sequential execution, all graph optimisations, and a one-line `ValueError` naming the file
when it is missing or unreadable. No torch: a robot's process imports this.
"""

from __future__ import annotations

from pathlib import Path

import onnxruntime as ort


def open_session(path: str | Path, threads: int = 1, *, what: str = "ONNX weights file",
                 hint: str = "make one with `hsi export`") -> ort.InferenceSession:
    """An onnxruntime CPU session on `threads` threads (intra- and inter-op). A one-line
    `ValueError` for a missing file ("`what` not found: path (`hint`)") or an unreadable one."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what} not found: {path} ({hint})")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = threads
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.log_severity_level = 3  # errors only: a robot's log is not the place for optimiser notes
    try:
        return ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises its own pybind types (InvalidProtobuf, Fail, ...)
        raise ValueError(f"{path}: not a readable ONNX model ({type(e).__name__})") from None
