"""Decoding the detector's raw rows: anchors + pixel offsets, the sigmoid threshold, MediaPipe's
weighted non-maximum suppression, and the projection out of the letterbox."""

import numpy as np
import pytest

from hsi.vision.landmarks.anchors import ssd_anchors
from hsi.vision.landmarks.config import PalmConfig
from hsi.vision.landmarks.palm import decode, iou, palms, weighted_nms
from hsi.vision.landmarks.square import RotatedSquare

CFG = PalmConfig()


def raw(rows: dict[int, tuple[float, list[float]]]) -> tuple[np.ndarray, np.ndarray]:
    """2016 rows scored far below threshold except `rows`: index -> (raw score, first 18 values)."""
    boxes, scores = np.zeros((2016, 18), np.float32), np.full(2016, -20.0, np.float32)
    for i, (score, values) in rows.items():
        scores[i] = score
        boxes[i, :len(values)] = values
    return boxes, scores


def test_a_row_decodes_to_its_anchor_plus_offsets_in_input_pixels():
    a = ssd_anchors()
    i = 24 * 24 * 2 + 5 * 12 * 6  # first anchor of the stride-16 cell in row 5, column 0: centre (0.5/12, 5.5/12)
    values = [19.2, -9.6, 48.0, 96.0] + [1.92 * k for k in range(14)]
    scores, boxes, kps = decode(*raw({i: (2.0, values)}), a, CFG)
    assert scores == pytest.approx([1 / (1 + np.exp(-2.0))])
    cx, cy = 0.5 / 12 + 0.1, 5.5 / 12 - 0.05
    assert boxes[0] == pytest.approx([cx - 0.125, cy - 0.25, cx + 0.125, cy + 0.25])
    assert kps[0, 3] == pytest.approx([0.5 / 12 + 0.06, 5.5 / 12 + 0.07])


def test_the_sigmoid_threshold_keeps_only_rows_above_it():
    a = ssd_anchors()
    # sigmoid(-0.5) = 0.38 is above the default 0.3, sigmoid(-1) = 0.27 is not; 0.5 keeps neither
    got = decode(*raw({10: (-0.5, []), 20: (-1.0, [])}), a, CFG)[0]
    assert got == pytest.approx([1 / (1 + np.exp(0.5))])
    assert len(decode(*raw({10: (-0.5, []), 20: (-1.0, [])}), a, PalmConfig(min_score=0.5))[0]) == 0
    # raw scores are clipped before the sigmoid: no overflow warnings, still a score of ~1
    assert decode(*raw({30: (1e6, [])}), a, CFG)[0] == pytest.approx([1.0])


def test_iou():
    box = np.array([0, 0, 2, 2], np.float32)
    assert iou(box, np.array([[1, 0, 3, 2], [5, 5, 6, 6], [0, 0, 2, 2]], np.float32)) == pytest.approx([1 / 3, 0, 1])


def test_weighted_nms_merges_overlapping_boxes_into_their_score_weighted_mean():
    scores = np.array([0.6, 0.9, 0.8])
    boxes = np.array([[0.1, 0.1, 0.3, 0.3], [0.5, 0.5, 0.7, 0.7], [0.52, 0.5, 0.72, 0.7]])
    kps = np.stack([np.full((7, 2), v) for v in (0.2, 0.6, 0.62)])
    merged = weighted_nms(scores, boxes, kps, 0.3)
    assert [m[0] for m in merged] == [0.9, 0.6]  # best first, each group keeps its best score
    w = np.array([0.9, 0.8]) / 1.7
    assert merged[0][1] == pytest.approx(w[0] * boxes[1] + w[1] * boxes[2])
    assert merged[0][2] == pytest.approx(np.full((7, 2), w[0] * 0.6 + w[1] * 0.62))
    assert merged[1][1] == pytest.approx(boxes[0])


def test_palms_come_out_of_the_letterbox_in_frame_pixels():
    """On a 640x480 frame the detector sees a 640x640 square from y = -80: input (0.5, 0.5) is the
    frame's centre, and input units are 640 px."""
    a = ssd_anchors()
    i = int(np.argmin(np.abs(a - 0.5).sum(1)))  # an anchor at the input's centre, or next to it
    dx, dy = (0.5 - a[i]) * 192
    boxes, scores = raw({i: (5.0, [dx, dy, 19.2, 38.4] + [dx, dy] * 7)})
    (palm,) = palms(boxes, scores, a, RotatedSquare.around_frame(640, 480), CFG)
    assert palm.box == pytest.approx([320 - 32, 240 - 64, 320 + 32, 240 + 64], abs=1e-3)
    assert palm.keypoints[0] == pytest.approx([320, 240], abs=1e-3)
