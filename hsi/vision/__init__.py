"""The operator's eyes: silhouette pipeline, SqueezeNet classifier, temporal filter.

    from hsi.vision import GestureClassifier
    clf = GestureClassifier.load()      # shipped weights
    clf.predict(frame).gesture          # "C", "Fist", "L", "Ok", "Palm", "Peace" or "None"

Run-time modules, building blocks first: `config` (typed settings), `preprocess` (the one
pipeline), `shapes` (silhouette geometry), `dataset` (labelled folders, reading images), `render`
(synthetic silhouettes), `model` (SqueezeNet 1.1), `weights`, `classifier`, `filter`, `eyes`,
`cli`. Frame sources are `hsi.sources` (which imports no vision: a rendered hand's renderer,
`render.HandRenderer`, is passed to it). Training-only code lives in `hsi.vision.training`, which none of them imports.
Heavy imports (torch) happen on first use of a name below.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hsi.vision.classifier import GestureClassifier, Prediction
    from hsi.vision.eyes import VisionEyes, make_eyes
    from hsi.vision.filter import GestureFilter

__all__ = ["GestureClassifier", "Prediction", "GestureFilter", "VisionEyes", "make_eyes"]

_WHERE = {
    "GestureClassifier": "hsi.vision.classifier",
    "Prediction": "hsi.vision.classifier",
    "GestureFilter": "hsi.vision.filter",
    "VisionEyes": "hsi.vision.eyes",
    "make_eyes": "hsi.vision.eyes",
}


def __getattr__(name: str):
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'hsi.vision' has no attribute {name!r}")
