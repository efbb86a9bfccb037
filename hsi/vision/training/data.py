"""The dataset for training: the block split.

Consecutive frame numbers are near-identical video frames, so the split is by contiguous blocks of
frame numbers with a guard band dropped around every held-out block: never at random.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsi import GESTURES
from hsi.vision.dataset import Sample


@dataclass(frozen=True)
class Split:
    train: list[Sample]
    val: list[Sample]
    test: list[Sample]


def split_blocks(samples: list[Sample], *, val_fraction: float, test_fraction: float, block_frames: int,
                 guard_frames: int) -> Split:
    """Per class: cut the frame numbers into blocks of `block_frames`; evenly spaced blocks go to
    validation and test (alternating), the rest to training minus `guard_frames` on each side of
    every held-out block. Deterministic."""
    train: list[Sample] = []
    val: list[Sample] = []
    test: list[Sample] = []
    for lab in GESTURES:
        cls = sorted((s for s in samples if s.label == lab), key=lambda s: s.frame)
        if not cls:
            continue
        first = cls[0].frame
        block = lambda s: (s.frame - first) // block_frames  # noqa: E731
        n_blocks = block(cls[-1]) + 1
        n_val = max(1, round(n_blocks * val_fraction)) if val_fraction > 0 else 0
        n_test = max(1, round(n_blocks * test_fraction)) if test_fraction > 0 else 0
        n_held = min(n_val + n_test, max(0, n_blocks - 1))
        # evenly spaced held-out blocks, centred in their strides
        held = [int((i + 0.5) * n_blocks / n_held) for i in range(n_held)] if n_held else []
        kinds = {}
        v = t = 0
        for i, b in enumerate(held):  # alternate val/test until each has its share
            if (i % 2 == 0 and v < n_val) or t >= n_test:
                kinds[b], v = "val", v + 1
            else:
                kinds[b], t = "test", t + 1
        held_frames = [s.frame for s in cls if block(s) in kinds]
        held_arr = np.asarray(held_frames) if held_frames else np.zeros(0, int)
        for s in cls:
            k = kinds.get(block(s))
            if k == "val":
                val.append(s)
            elif k == "test":
                test.append(s)
            elif held_arr.size == 0 or np.abs(held_arr - s.frame).min() > guard_frames:
                train.append(s)
    return Split(train, val, test)
