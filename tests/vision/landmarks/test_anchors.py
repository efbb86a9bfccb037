"""The palm detector's anchors against MediaPipe's documented layout (palm_detection_cpu.pbtxt:
192x192 input, strides 8, 16, 16, 16, one aspect ratio plus the interpolated scale, 2016 boxes)."""

import numpy as np

from hsi.vision.landmarks.anchors import ssd_anchors
from hsi.vision.landmarks.config import AnchorConfig


def test_2016_anchors_as_the_detector_has_rows():
    a = ssd_anchors()
    assert a.shape == (2016, 2) and a.dtype == np.float32
    assert ((a > 0) & (a < 1)).all()


def test_stride_8_grid_then_stride_16_grid():
    a = ssd_anchors()
    fine, coarse = a[:24 * 24 * 2], a[24 * 24 * 2:]
    assert len(coarse) == 12 * 12 * 6
    # 24x24 cells, 2 anchors each, row-major (y then x), centres at (i + 0.5) / 24
    cells = fine.reshape(24, 24, 2, 2)
    assert np.allclose(cells[:, :, 0], cells[:, :, 1])  # the anchors of one cell share its centre
    assert np.allclose(cells[3, 5, 0], [5.5 / 24, 3.5 / 24])
    assert np.allclose(fine[0], [0.5 / 24, 0.5 / 24]) and np.allclose(fine[2], [1.5 / 24, 0.5 / 24])
    # 12x12 cells, the three stride-16 layers' 2 anchors each = 6 per cell
    cells = coarse.reshape(12, 12, 6, 2)
    assert np.allclose(cells.min(axis=2), cells.max(axis=2))
    assert np.allclose(cells[11, 0, 0], [0.5 / 12, 11.5 / 12]) and np.allclose(coarse[-1], [11.5 / 12, 11.5 / 12])


def test_layers_of_one_stride_share_a_map_only_when_consecutive():
    assert len(ssd_anchors(AnchorConfig(strides=(8, 16, 8)))) == 24 * 24 * 2 + 12 * 12 * 2 + 24 * 24 * 2
    assert len(ssd_anchors(AnchorConfig(strides=(16,), interpolated_scale=False))) == 12 * 12
