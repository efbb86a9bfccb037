"""Typed settings of the hand-landmark pipeline, with MediaPipe's constants as defaults.

Every default below is MediaPipe's (hand tracking as shipped in the `mediapipe==0.10.21` wheel),
read from its graph files; the file each comes from is named in the field's description:

| graph file (google-ai-edge/mediapipe, `mediapipe/modules/`) | what it sets |
|---|---|
| `palm_detection/palm_detection_cpu.pbtxt` | detector input, SSD anchors, box decoding, score threshold, NMS |
| `hand_landmark/palm_detection_detection_to_roi.pbtxt` | the crop around a detected palm (scale 2.6, shift -0.5) |
| `hand_landmark/hand_landmark_cpu.pbtxt` | landmark input 224, presence threshold 0.5, z scaling 0.4 |
| `hand_landmark/hand_landmark_landmarks_to_roi.pbtxt` | the next frame's crop from landmarks (scale 2.0, shift -0.1) |

The fields that are ours (not MediaPipe's) say so: the zoom-out retry and the contrast
normalisation of greyscale frames.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

GreyContrast = Literal["none", "equalize", "clahe"]
"""How a greyscale frame's contrast is normalised (`hsi.vision.landmarks.image`)."""


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class AnchorConfig(_Frozen):
    """SSD anchors of the palm detector (`SsdAnchorsCalculatorOptions` in palm_detection_cpu.pbtxt).

    With `fixed_anchor_size` every anchor is 1x1 (the model regresses absolute box sizes), so the
    options MediaPipe also sets there and that only size anchors (`min_scale` 0.1484375,
    `max_scale` 0.75) change nothing and are left out."""

    input_size: int = Field(192, description="detector input side (px)")
    strides: tuple[int, ...] = Field((8, 16, 16, 16), description="stride (px) of each SSD layer; consecutive "
                                     "layers of one stride share one feature map")
    offset: float = Field(0.5, description="anchor centre within its feature-map cell (cells)")
    aspect_ratios: tuple[float, ...] = Field((1.0,), description="one anchor per aspect ratio per layer per cell")
    interpolated_scale: bool = Field(True, description="one more anchor per layer per cell "
                                     "(`interpolated_scale_aspect_ratio` 1.0, MediaPipe's default)")


class PalmConfig(_Frozen):
    """Decoding the detector's output (`TensorsToDetectionsCalculatorOptions`,
    `NonMaxSuppressionCalculatorOptions` in palm_detection_cpu.pbtxt)."""

    anchors: AnchorConfig = AnchorConfig()
    num_keypoints: int = Field(7, description="palm keypoints per box; the crop uses two: 0 the wrist's "
                               "centre, 2 the middle finger's MCP joint (palm_detection_detection_to_roi.pbtxt)")
    coord_scale: float = Field(192.0, description="raw box and keypoint offsets are in input pixels (x/y/w/h_scale)")
    score_clip: float = Field(100.0, description="raw scores are clipped to +-this before the sigmoid")
    min_score: float = Field(0.3, ge=0, le=1, description="a palm's sigmoid score must exceed this. MediaPipe's "
                             "is 0.5 (min_detection_confidence); ours is lower because the landmark model's "
                             "presence score rejects what is not a hand: on greyscale photos it finds more hands, "
                             "and no more false ones (docs/results.md)")
    nms_iou: float = Field(0.3, ge=0, le=1, description="weighted NMS merges boxes overlapping more (IoU)")


class RoiConfig(_Frozen):
    """A rotated square crop from a rotated rectangle (`RectTransformationCalculatorOptions`):
    shifted along its own axes by fractions of its sides, then squared on its longer side and
    scaled. Negative `shift_y` moves towards the fingers."""

    scale: float = Field(description="side of the square crop over the rectangle's longer side")
    shift_y: float = Field(description="shift along the wrist-to-fingers axis (fraction of the rectangle's height; "
                           "negative: towards the fingers)")


class LandmarkerConfig(_Frozen):
    """The whole pipeline: detector, crops, landmark model, tracking, and our two additions."""

    palm: PalmConfig = PalmConfig()
    palm_roi: RoiConfig = Field(RoiConfig(scale=2.6, shift_y=-0.5), description="crop around a detected palm "
                                "(palm_detection_detection_to_roi.pbtxt)")
    track_roi: RoiConfig = Field(RoiConfig(scale=2.0, shift_y=-0.1), description="next frame's crop from this "
                                 "frame's landmarks (hand_landmark_landmarks_to_roi.pbtxt)")
    landmark_size: int = Field(224, description="landmark model input side (px)")
    min_presence: float = Field(0.5, ge=0, le=1, description="a hand is there when the landmark model's presence "
                                "score reaches this (`ThresholdingCalculator`, min_tracking_confidence)")
    z_scale: float = Field(0.4, gt=0, description="the model's z over its x scale (`normalize_z`)")
    max_palms: int = Field(2, ge=1, description="ours: palms (best first) given to the landmark model before "
                           "a detection gives up (MediaPipe takes the best `num_hands`=1)")
    refine: bool = Field(True, description="ours, photo mode only (tracking=False): after a detection, the landmark "
                         "model runs once more on the crop its own landmarks give (what a track's next frame sees); "
                         "on greyscale photos the points then agree with the colour photo's more often "
                         "(docs/results.md)")
    retry_border: float = Field(0.25, ge=0, description="ours: when a detection finds no hand it looks again at "
                                "the frame inside a black border this wide (fraction of the longer side, each "
                                "side): hands that fill the frame are too large for its anchors; 0 turns it off")
    grey_contrast: GreyContrast = Field(
        "none", description="ours: contrast normalisation of greyscale frames before both models (colour "
        "frames are left as they are): none, global histogram equalisation, or CLAHE")
