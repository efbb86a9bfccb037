"""The palm detector: MediaPipe's SSD on a 192x192 letterboxed frame, decoded to palms.

    palms = PalmDetector(session).detect(rgb, RotatedSquare.around_frame(w, h))   # best first

Decoding (`TensorsToDetectionsCalculator`, palm_detection_cpu.pbtxt): each of the 2016 output
rows holds 18 numbers, offsets in input pixels from its anchor: box centre x, y, width, height,
then 7 keypoints (x, y). Its score is sigmoid(clip(raw, +-100)); rows above 0.5 are kept, then
merged by weighted non-maximum suppression (`NonMaxSuppressionCalculator`, WEIGHTED): the best
box takes every box overlapping it by IoU > 0.3, and becomes their score-weighted mean (box and
keypoints) with its own score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsi.vision.landmarks.anchors import ssd_anchors
from hsi.vision.landmarks.config import PalmConfig
from hsi.vision.landmarks.square import RotatedSquare

INPUT = "image"  # (1, 192, 192, 3) float32 RGB in [0, 1]
OUTPUTS = ("boxes", "scores")  # (1, 2016, 18) raw rows, (1, 2016, 1) raw scores; named by convert_hand_models.py


@dataclass(frozen=True)
class Palm:
    """One detected palm, in frame pixels."""

    score: float  # 0..1, the detector's sigmoid score
    box: np.ndarray  # (4,) float32 x0, y0, x1, y1 of the palm's box, axis-aligned on the detector input
    keypoints: np.ndarray  # (7, 2) float32 x, y: 0 the wrist's centre, 2 the middle finger's MCP joint


def sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def decode(raw_boxes: np.ndarray, raw_scores: np.ndarray, anchors: np.ndarray,
           cfg: PalmConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 18) raw rows, (N,) raw scores, (N, 2) anchor centres -> the rows over the score
    threshold: scores (M,), boxes (M, 4) x0 y0 x1 y1 and keypoints (M, K, 2), all normalised to
    the detector input."""
    scores = sigmoid(np.clip(raw_scores, -cfg.score_clip, cfg.score_clip))
    keep = scores > cfg.min_score
    rows, anchors = raw_boxes[keep] / cfg.coord_scale, anchors[keep]
    centre = rows[:, 0:2] + anchors
    half = rows[:, 2:4] / 2
    keypoints = rows[:, 4:4 + 2 * cfg.num_keypoints].reshape(-1, cfg.num_keypoints, 2) + anchors[:, None, :]
    return scores[keep], np.hstack([centre - half, centre + half]), keypoints


def iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Intersection over union of one (4,) x0 y0 x1 y1 box with each of (M, 4)."""
    lo, hi = np.maximum(box[:2], boxes[:, :2]), np.minimum(box[2:], boxes[:, 2:])
    inter = np.prod(np.clip(hi - lo, 0, None), axis=1)
    area = lambda b: np.prod(np.clip(b[..., 2:] - b[..., :2], 0, None), axis=-1)  # noqa: E731
    union = area(box) + area(boxes) - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


def weighted_nms(scores: np.ndarray, boxes: np.ndarray, keypoints: np.ndarray,
                 min_iou: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """MediaPipe's weighted NMS -> [(score, box (4,), keypoints (K, 2))], best first."""
    order = np.argsort(-scores, kind="stable")
    scores, boxes, keypoints = scores[order], boxes[order], keypoints[order]
    merged = []
    while len(scores):
        group = iou(boxes[0], boxes) > min_iou
        group[0] = True  # the best box is always its own group (even a degenerate one)
        w = scores[group][:, None]
        merged.append((float(scores[0]), (w * boxes[group]).sum(0) / w.sum(),
                       (w[:, :, None] * keypoints[group]).sum(0) / w.sum()))
        scores, boxes, keypoints = scores[~group], boxes[~group], keypoints[~group]
    return merged


def palms(rows: np.ndarray, raw_scores: np.ndarray, anchors: np.ndarray, square: RotatedSquare,
          cfg: PalmConfig) -> list[Palm]:
    """The detector's raw output on `square` -> palms in frame px, best first."""
    found = weighted_nms(*decode(rows, raw_scores, anchors, cfg), cfg.nms_iou)
    return [Palm(score, square.to_frame(box.reshape(2, 2)).reshape(4), square.to_frame(kps))
            for score, box, kps in found]


class PalmDetector:
    """The detector model behind its preprocessing and decoding."""

    def __init__(self, session, cfg: PalmConfig = PalmConfig()) -> None:
        self.session = session
        self.cfg = cfg
        self.anchors = ssd_anchors(cfg.anchors)

    def raw(self, tensor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, S, 3) float32 RGB in [0, 1] -> raw rows (N, 18) and raw scores (N,)."""
        rows, scores = self.session.run(list(OUTPUTS), {INPUT: tensor[None]})
        return rows[0], scores[0, :, 0]

    def detect(self, rgb: np.ndarray, square: RotatedSquare) -> list[Palm]:
        """Palms in the upright `square` of an (H, W, 3) uint8 RGB frame, best first."""
        size = self.cfg.anchors.input_size
        tensor = square.crop(rgb, size).astype(np.float32) / 255.0
        return palms(*self.raw(tensor), self.anchors, square, self.cfg)
