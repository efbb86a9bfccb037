"""One hand's 21 landmarks per frame: detect a palm, crop, run the landmark model, track.

    lm = load_landmarker(threads=1, tracking=True)    # hsi.vision.landmarks.models
    hand = lm.find(frame)    # uint8 BGR (H, W, 3) or grey (H, W) -> HandLandmarks | None
    lm.reset()               # forget the tracked hand: the next find runs the detector

Tracking is MediaPipe's (hand_landmark_tracking_cpu.pbtxt): while the landmark model finds the
hand (presence >= 0.5), this frame's landmarks give the next frame's crop and the detector does
not run. Unlike MediaPipe, a frame whose tracked crop loses the hand runs the detector at once,
on that same frame, instead of returning nothing and detecting on the next.

Detection (the first frame, after a loss, every frame with `tracking=False`): the detector on
the letterboxed frame, its best palms (`max_palms`) to the landmark model, the first with
presence >= 0.5 is the hand; when there is none, the same again on the frame inside a black
border (`retry_border`: hands that fill the frame are larger than any palm the detector learnt).
In photo mode (`tracking=False`) with `refine`, the hand found from a palm is looked at once
more, in the crop its own landmarks give (the crop a track's next frame would use), and that
answer is kept when it has a hand; a track does this on its next frame anyway, so a tracking
landmarker skips it and a detection frame costs one landmark run less.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsi.vision.landmarks.config import LandmarkerConfig
from hsi.vision.landmarks.hand_model import HandModel
from hsi.vision.landmarks.image import model_rgb
from hsi.vision.landmarks.palm import PalmDetector
from hsi.vision.landmarks.roi import landmarks_roi, palm_roi
from hsi.vision.landmarks.square import RotatedSquare


@dataclass(frozen=True)
class HandLandmarks:
    """One hand in one frame.

    `points` index MediaPipe's 21 landmarks: 0 wrist; thumb 1 CMC, 2 MCP, 3 IP, 4 tip; then index
    (5 MCP, 6 PIP, 7 DIP, 8 tip), middle (9-12), ring (13-16), pinky (17-20).

    `handedness` is the probability that this is the person's right hand in the frame as given
    (a camera's own view, not mirrored). MediaPipe's model scores the label "Left" with this same
    number because MediaPipe assumes a mirrored (selfie-view) input: in a mirrored image the
    person's right hand looks like a left hand. So for a frame that was mirrored before it got
    here, 1 - handedness is the probability of the right hand. A horizontally flipped frame
    gives about 1 - handedness."""

    points: np.ndarray  # (21, 3) float32: x, y frame px; z depth relative to the wrist (nearer < 0), same px scale
    presence: float  # 0..1, the landmark model's hand-presence score
    handedness: float  # 0..1, probability it is the person's right hand (see above)
    box: np.ndarray  # (4, 2) float32 corners (frame px) of the rotated crop: the crop's top-left, top-right,
    #                  bottom-right, bottom-left, its top towards the fingers
    palm_score: float  # 0..1, the detector's score of the palm that started this track
    tracked: bool  # True when this frame's crop came from the previous frame's landmarks


@dataclass
class LandmarkerStats:
    """Counters since the landmarker was made (for benchmarks): frames given to `find`, detector
    runs (a retry counts as one more), and zoom-out retries."""

    frames: int = 0
    detector_runs: int = 0
    retries: int = 0


class HandLandmarker:
    """Palm detector + landmark model + tracking of one hand (see the module docstring)."""

    def __init__(self, detector: PalmDetector, hand_model: HandModel, cfg: LandmarkerConfig = LandmarkerConfig(),
                 tracking: bool = True) -> None:
        self.detector = detector
        self.hand_model = hand_model
        self.cfg = cfg
        self.tracking = tracking
        self.stats = LandmarkerStats()
        self._last: HandLandmarks | None = None  # the tracked hand, None when there is none

    def reset(self) -> None:
        """Forget the tracked hand: the next `find` runs the detector."""
        self._last = None

    def find(self, frame: np.ndarray) -> HandLandmarks | None:
        """The hand in a uint8 BGR (H, W, 3) or grey (H, W) / (H, W, 1) frame, or None."""
        rgb = model_rgb(frame, self.cfg.grey_contrast)
        self.stats.frames += 1
        hand = None
        if self.tracking and self._last is not None:
            hand = self._look(rgb, landmarks_roi(self._last.points, self.cfg.track_roi), self._last.palm_score, True)
        if hand is None:
            hand = self._detect(rgb)
        self._last = hand if self.tracking else None
        return hand

    def _look(self, rgb: np.ndarray, square: RotatedSquare, palm_score: float, tracked: bool) -> HandLandmarks | None:
        points, presence, handedness = self.hand_model.run(rgb, square)
        if presence < self.cfg.min_presence:
            return None
        return HandLandmarks(points, presence, handedness, square.corners(), palm_score, tracked)

    def _detect(self, rgb: np.ndarray) -> HandLandmarks | None:
        h, w = rgb.shape[:2]
        hand = self._detect_in(rgb, RotatedSquare.around_frame(w, h))
        if hand is None and self.cfg.retry_border > 0:
            self.stats.retries += 1
            hand = self._detect_in(rgb, RotatedSquare.around_frame(w, h, self.cfg.retry_border))
        return hand

    def _detect_in(self, rgb: np.ndarray, square: RotatedSquare) -> HandLandmarks | None:
        """The detector on `square`, then the landmark model on its best palms (and once more on
        the crop the first hand's landmarks give, with `refine` in photo mode)."""
        self.stats.detector_runs += 1
        for palm in self.detector.detect(rgb, square)[:self.cfg.max_palms]:
            hand = self._look(rgb, palm_roi(palm, self.cfg.palm_roi), palm.score, False)
            if hand is not None:
                if self.cfg.refine and not self.tracking:  # a track's next frame does the same
                    hand = self._look(rgb, landmarks_roi(hand.points, self.cfg.track_roi), palm.score, False) or hand
                return hand
        return None
