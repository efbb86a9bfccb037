"""Weights on disk: one torch file holding the model config, labels and a BN-fused fp16 state dict.

Format (`torch.save` of a plain dict, readable with `weights_only=True`):
    {"format": "hsi-gesture-squeezenet/1", "labels": [...], "model": ModelConfig dict,
     "preprocess": PreprocessConfig dict, "dtype": "float16" | "float32", "state_dict": {...}}
BatchNorm is folded into the convolutions before saving, so the file loads into a fused model.
"""

from __future__ import annotations

from pathlib import Path

import torch

from hsi import GESTURES
from hsi.vision.config import ModelConfig, PreprocessConfig, RejectConfig
from hsi.vision.model import SqueezeNet, build_model, fuse_batchnorm
# where weights live is torch-free (a robot's onnxruntime classifier reads it too); named here as before
from hsi.vision.weights_path import DEFAULT_WEIGHTS, ENV_VAR, WEIGHTS_DIR, default_weights_path, sha256

__all__ = ["DEFAULT_WEIGHTS", "ENV_VAR", "FORMAT", "WEIGHTS_DIR", "default_weights_path", "load_weights",
           "save_weights", "sha256"]
FORMAT = "hsi-gesture-squeezenet/2"  # /2: the hand-centred pipeline; /1 files (centre crop) are refused


def save_weights(model: SqueezeNet, path: str | Path, preprocess: PreprocessConfig, *,
                 reject: RejectConfig = RejectConfig(), meta: dict | None = None,
                 dtype: torch.dtype = torch.float16) -> Path:
    """Fuse a copy of `model` (a no-op for an already fused one) and write it to `path`; `meta`
    is a JSON-able dict stored with it (an adapted model names its base there). Returns the path."""
    import copy

    fused = fuse_batchnorm(copy.deepcopy(model).eval())
    state = {k: v.detach().to(dtype) for k, v in fused.state_dict().items()}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format": FORMAT, "labels": list(GESTURES), "model": model.cfg.model_dump(),
                "preprocess": preprocess.model_dump(), "reject": reject.model_dump(),
                "dtype": str(dtype).removeprefix("torch."), "meta": meta or {}, "state_dict": state}, path)
    return path


def load_weights(path: str | Path) -> tuple[SqueezeNet, PreprocessConfig, RejectConfig]:
    """(fused fp32 model in eval mode, its preprocessing config, its reject rule). `ValueError`
    with one line on a missing, unreadable or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"weights file not found: {path} (train with `hsi train` or pass --weights)")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for a corrupt file
        raise ValueError(f"{path}: not a readable weights file ({type(e).__name__})") from None
    if isinstance(blob, dict) and blob.get("format") == "hsi-gesture-squeezenet/1":
        raise ValueError(f"{path}: weights for the old centre-crop pipeline (format /1); retrain with `hsi train` "
                         "or use the shipped weights")
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise ValueError(f"{path}: not an hsi gesture weights file (expected format {FORMAT})")
    if tuple(blob["labels"]) != GESTURES:
        raise ValueError(f"{path}: labels {blob['labels']} differ from hsi.GESTURES {GESTURES}")
    cfg = ModelConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in blob["model"].items()})
    pre = PreprocessConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in blob["preprocess"].items()})
    rej = RejectConfig(**blob.get("reject", {}))
    model = fuse_batchnorm(build_model(cfg).eval())
    model.load_state_dict({k: v.float() for k, v in blob["state_dict"].items()})
    return model.eval(), pre, rej
