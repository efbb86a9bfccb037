"""The palm detector's SSD anchors: one centre per output row of the detector.

MediaPipe's `SsdAnchorsCalculator` with the palm detector's options (`AnchorConfig`): layers of
one stride share a feature map of side ceil(192 / stride); each layer puts, in every cell, one
anchor per aspect ratio plus one at the interpolated scale. For strides 8, 16, 16, 16 that is a
24x24 map with 2 anchors per cell (1152) followed by a 12x12 map with 3 x 2 = 6 per cell (864):
2016 anchors, row-major over the cells (y, then x), the anchors of a cell consecutive.

Every anchor is 1x1 (`fixed_anchor_size`), so only centres are kept.
"""

from __future__ import annotations

import math
from itertools import groupby

import numpy as np

from hsi.vision.landmarks.config import AnchorConfig


def anchors_per_cell(cfg: AnchorConfig) -> int:
    """Anchors one layer puts in each cell of its feature map."""
    return len(cfg.aspect_ratios) + int(cfg.interpolated_scale)


def ssd_anchors(cfg: AnchorConfig = AnchorConfig()) -> np.ndarray:
    """(N, 2) float32 anchor centres (x, y), normalised to the detector input (0..1)."""
    blocks = []
    for stride, layers in groupby(cfg.strides):
        side = math.ceil(cfg.input_size / stride)
        per_cell = anchors_per_cell(cfg) * len(list(layers))
        centres = (np.arange(side, dtype=np.float32) + cfg.offset) / side
        ys, xs = np.meshgrid(centres, centres, indexing="ij")  # (side, side): row y, column x
        grid = np.stack([xs.ravel(), ys.ravel()], axis=1)  # (side^2, 2), y-major
        blocks.append(np.repeat(grid, per_cell, axis=0))
    return np.concatenate(blocks).astype(np.float32)
