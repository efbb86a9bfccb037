"""One way to open an ONNX model on onnxruntime's CPU provider, for every model the vision side
runs (the gesture classifier, the hand detector and landmark models): a set number of threads,
sequential execution, all graph optimisations, `SESSION_CONFIG`, and a one-line `ValueError` naming the file
when it is missing or unreadable. No torch: a robot's process imports this.
"""

from __future__ import annotations

from pathlib import Path

import onnxruntime as ort

# onnxruntime's session config entries for every hsi model. session.x64quantprecision = 1: on
# x86-64, int8 convolutions run on the U8U8 kernels, which sum exactly on every x86 CPU; the
# default U8S8 ones sum pairs of uint8 x int8 products in saturating 16 bits on CPUs with AVX2
# but no VNNI, which moves this model's probabilities by up to 0.4 (`scripts/bench_onnx.py`,
# `--cpus`). Other CPUs (ARM: a Raspberry Pi) and fp32 models ignore it.
SESSION_CONFIG = {"session.x64quantprecision": "1"}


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
    for key, value in SESSION_CONFIG.items():
        opts.add_session_config_entry(key, value)
    try:
        return ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises its own pybind types (InvalidProtobuf, Fail, ...)
        raise ValueError(f"{path}: not a readable ONNX model ({type(e).__name__})") from None
