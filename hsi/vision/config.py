"""Typed configuration of the vision side: preprocessing, model, training, filter, renderer.

Every model is a frozen pydantic v2 model; units are in the field descriptions. Two training
presets exist: `TrainConfig.fast()` (the shipped default) and `TrainConfig.paper()` (the recipe of arXiv 2102.02439, Section III: SGD lr 0.001, momentum 0.9,
weight decay 0.0002, batch 2, 10 epochs, 90/10 split at 240x240 px without normalisation layers).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class PreprocessConfig(_Frozen):
    """Frame -> binary mask -> hand-centred silhouette -> model input (`hsi.vision.preprocess`)."""

    work_size: int = Field(256, ge=32, description="longer side (px) of the working mask every frame is "
                           "scaled to before thresholding (up for a low-resolution mask, down for a camera)")
    silhouette_size: int = Field(240, description="side (px) of the square hand-centred silhouette")
    blur_kernel: int = Field(5, description="Gaussian blur kernel side (px, odd) before thresholding")
    threshold: int | None = Field(
        None, ge=0, le=255, description="fixed binary threshold (0..255); None = Otsu's threshold"
    )
    min_threshold: int = Field(
        64, ge=0, le=255, description="floor (0..255) under Otsu's threshold, so that a dark, noisy, "
        "handless frame thresholds to black instead of to noise"
    )
    min_hand_area: float = Field(0.004, ge=0, le=1, description="smallest hand: its component's share of "
                                 "the frame's area (0..1); below it the frame has no hand")
    hole_fill: float = Field(0.04, ge=0, description="holes of the hand smaller than this many squared palm radii "
                             "are filled (the dataset's Ok rings enclose 0.1..0.5 r^2, a speck of skin-mask noise "
                             "under 0.02)")
    edge_tolerance: float = Field(0.012, ge=0, description="a hand this close to a frame edge (fraction of the "
                                  "longer side) touches it")
    bottom_prior: float = Field(1.5, ge=1, description="weight of the bottom edge's contact when choosing the "
                                "edge the arm enters from")
    arm_tilt_keep: float = Field(12.0, ge=0, le=90, description="the hand is turned until its arm is at most this "
                                 "many degrees from straight down (a smaller tilt is the hand's own and kept)")
    palm_reach: float = Field(3.5, gt=0, description="the palm is the largest disc within this many largest-disc "
                              "radii of the hand's far end (fingertips) from the arm's edge")
    forearm_keep: float = Field(1.6, gt=0, description="the forearm is cut this many palm radii beyond the palm "
                                "centre, perpendicular to the arm")
    margin: float = Field(0.06, ge=0, lt=0.5, description="free border (fraction of the side) around the hand, "
                          "except at the arm's cut, which lies on the bottom edge")
    bg_diff_threshold: int = Field(
        30, ge=0, le=255, description="background subtraction: grey-level difference (0..255) that counts "
        "as foreground"
    )


class ModelConfig(_Frozen):
    """SqueezeNet 1.1 (Iandola et al. 2016) and the variants this project can ship."""

    input_size: int = Field(80, ge=32, description="side (px) of the square greyscale model input")
    width: float = Field(0.5, gt=0, le=2, description="multiplier on every Fire module's channel counts")
    batch_norm: bool = Field(True, description="BatchNorm after every convolution (fused away at export)")
    final_relu: bool = Field(False, description="ReLU on the class map before pooling, as in SqueezeNet")
    dropout: float = Field(0.3, ge=0, lt=1, description="dropout probability before the classifier conv")
    num_classes: int = Field(7, description="len(hsi.GESTURES)")

    @classmethod
    def squeezenet11(cls, input_size: int = 80) -> ModelConfig:
        """Plain SqueezeNet 1.1: full width, no normalisation, ReLU before pooling, dropout 0.5."""
        return cls(input_size=input_size, width=1.0, batch_norm=False, final_relu=True, dropout=0.5)


class AugmentConfig(_Frozen):
    """`hsi.vision.training.augment.other_pipeline`: probabilities (0..1) of each transformation
    of a real mask, drawn independently per sample (a mirror is always drawn with 1/2)."""

    clean_p: float = Field(0.25, ge=0, le=1, description="share of real samples given exactly as captured")
    tight_p: float = Field(0.2, ge=0, le=1, description="a region of interest the hand fills, arm cut under the wrist")
    frame_p: float = Field(0.2, ge=0, le=1, description="the hand at another size (a fifth of the frame to all of "
                           "it) in a frame of another aspect")
    camera_p: float = Field(0.35, ge=0, le=1, description="a 640x480 webcam frame (`framing.place`): the hand a fifth "
                            "of the frame to all of it, anywhere, tilted up to `camera_rotate_deg`, its arm off the "
                            "frame or ending mid-frame at a sleeve")
    camera_rotate_deg: float = Field(45.0, ge=0, description="max tilt (degrees) either way of a webcam framing")
    edge_p: float = Field(0.25, ge=0, le=1, description="the arm from the left, top or right edge")
    wrist_cut_p: float = Field(0.12, ge=0, le=1, description="the arm already cut: a floating hand")
    rotate_deg: float = Field(15.0, ge=0, description="max in-plane tilt (degrees) either way")
    morph_p: float = Field(0.3, ge=0, le=1, description="thicker or thinner fingers (dilate/erode)")
    ragged_p: float = Field(0.3, ge=0, le=1, description="ragged edges, small holes and specks")
    holes_p: float = Field(0.3, ge=0, le=1, description="holes of every size (1..20 % of the hand)")
    speckle_p: float = Field(0.25, ge=0, le=1, description="specks outside and pepper inside")
    low_res_p: float = Field(0.3, ge=0, le=1, description="a 36..140 px mask, sometimes scaled up blocky")
    texture_p: float = Field(0.12, ge=0, le=1, description="grey skin texture on a dark noisy background")

    @classmethod
    def none(cls) -> AugmentConfig:
        """Mirror only: every other transformation off (the ablation's baseline)."""
        return cls(clean_p=1.0, tight_p=0, frame_p=0, camera_p=0, edge_p=0, wrist_cut_p=0, rotate_deg=0, morph_p=0,
                   ragged_p=0, holes_p=0, speckle_p=0, low_res_p=0, texture_p=0)


class TrainConfig(_Frozen):
    """A training run. `fast()` is the shipped default, `paper()` the paper's recipe."""

    name: str = Field("fast", description="preset name, recorded in the manifest")
    model: ModelConfig = Field(default_factory=ModelConfig)
    augment: AugmentConfig | None = Field(default_factory=AugmentConfig, description="None = paper's "
                                          "fixed 8-fold augmentation only")
    optimizer: Literal["sgd", "adamw"] = "adamw"
    lr: float = Field(3e-3, gt=0, description="peak learning rate")
    momentum: float = Field(0.9, ge=0, description="SGD momentum")
    weight_decay: float = Field(2e-4, ge=0, description="L2 weight decay")
    schedule: Literal["constant", "onecycle"] = "onecycle"
    batch_size: int = Field(64, ge=1)
    epochs: int = Field(36, ge=1)
    samples_per_epoch: int | None = Field(
        5000, ge=1, description="training samples drawn per epoch (real, rendered and None together); "
        "None = one pass over the paper's 8-fold augmented training set"
    )
    rendered_fraction: float = Field(0.25, ge=0, lt=1, description="share of rendered silhouettes per epoch")
    unknown_fraction: float = Field(0.15, ge=0, lt=1, description="share of real hands showing a gesture outside "
                                    "our vocabulary (the `None` folders of other-hands), target None, per epoch")
    people: tuple[str, ...] = Field(("kojak", "emojinator", "stes"), description="real hand sets trained on "
                                    "(`hsi.vision.training.people`); kojak is the silhouettes folder, the others "
                                    "are used when other-hands is on the machine")
    other_people_share: float = Field(0.5, ge=0, le=1, description="share of a gesture's real frames drawn from the "
                                      "other people (split evenly among those who show it), the rest from kojak")
    none_fraction: float = Field(0.1, ge=0, lt=1, description="share of frames without a hand (or with a hand "
                                 "mostly out of view) per epoch")
    val_fraction: float = Field(0.1, ge=0, lt=1, description="share of each class's frames kept for validation")
    test_fraction: float = Field(0.1, ge=0, lt=1, description="share of each class's frames held out for test")
    block_frames: int = Field(24, ge=1, description="length (frames) of the contiguous blocks of the split")
    guard_frames: int = Field(3, ge=0, description="frames dropped on each side of a held-out block")
    label_smoothing: float = Field(0.05, ge=0, lt=1)
    seed: int = 0
    threads: int = Field(1, ge=1, description="torch intra-op threads during training")

    @classmethod
    def fast(cls) -> TrainConfig:
        return cls()

    @classmethod
    def paper(cls) -> TrainConfig:
        """arXiv 2102.02439, Section III-B: plain SqueezeNet 1.1 at 240 px, SGD, 10 epochs, 90/10."""
        return cls(
            name="paper",
            model=ModelConfig.squeezenet11(input_size=240),
            augment=None,
            optimizer="sgd",
            lr=1e-3,
            momentum=0.9,
            weight_decay=2e-4,
            schedule="constant",
            batch_size=2,
            epochs=10,
            samples_per_epoch=None,
            rendered_fraction=0.0,
            none_fraction=0.05,
            val_fraction=0.1,
            test_fraction=0.0,
            label_smoothing=0.0,
            people=("kojak",),
            unknown_fraction=0.0,
        )

    @classmethod
    def squeezenet11(cls) -> TrainConfig:
        """The fast recipe on plain SqueezeNet 1.1 (the comparison the issue asks for)."""
        return cls(name="squeezenet11", model=ModelConfig.squeezenet11())

    @classmethod
    def no_user_augment(cls) -> TrainConfig:
        """Ablation: the fast recipe without the other-pipeline augmentations (mirror only), to
        judge their value on the shift suites."""
        return cls(name="no-user-augment", augment=AugmentConfig.none())

    @classmethod
    def no_render(cls) -> TrainConfig:
        """Ablation: the fast recipe without rendered silhouettes."""
        return cls(name="no-render", rendered_fraction=0.0)

    @classmethod
    def preset(cls, name: str) -> TrainConfig:
        presets = {"fast": cls.fast, "paper": cls.paper, "squeezenet11": cls.squeezenet11,
                   "no-user-augment": cls.no_user_augment, "no-render": cls.no_render}
        if name not in presets:
            raise ValueError(f"unknown training preset {name!r}; choose one of {sorted(presets)}")
        return presets[name]()


class RejectConfig(_Frozen):
    """When a frame gives no command (`hsi.vision.classifier`): abstaining costs a frame, a wrong
    command costs the swarm. `min_confidence` 0.7 was chosen on webcam videos of three people's
    held-out frames (`scripts/bench_recognition.py`): at 0.8 a third of the rotated `stes` hand's
    gestures gave no event, at 0.7 one in six, with no wrong event at either and none on the
    training subject; 0.6 commanded more unknown gestures per frame."""

    min_confidence: float = Field(0.7, ge=0, le=1, description="the most probable label's probability (0..1) "
                                  "below which the frame abstains")
    min_margin: float = Field(0.3, ge=0, le=1, description="least gap (0..1) between the two most probable labels")
    max_second: float = Field(0.35, ge=0, description="a second blob at least this fraction of the hand's area: two "
                              "hands, or a hand and a face: abstain")


class FilterConfig(_Frozen):
    """Temporal filter over per-frame predictions (replaces the paper's 0.5 s throttle), with
    hysteresis: leaving a held gesture takes more evidence than entering one from no hand.
    Entering with 3 of 5 and letting go with 7 of 8 were chosen on webcam videos of three people
    (`scripts/bench_recognition.py --filter-sweep`): against 4 of 5 and 5 of 6, half the missed
    gestures of the rotated `stes` hand, a third less latency, no wrong event on any set, and
    still no false or missed event on the transition and flicker benches of `bench_vision.py`."""

    window: int = Field(5, ge=1, description="frames in the sliding window to enter a gesture from no hand "
                        "(5 frames = 167 ms at 30 fps)")
    min_votes: int = Field(3, ge=1, description="frames of `window` that must name the gesture")
    min_confidence: float = Field(0.5, ge=0, le=1, description="mean confidence (0..1) of those votes")
    switch_window: int = Field(6, ge=1, description="frames in the window to leave a held gesture for another")
    switch_votes: int = Field(5, ge=1, description="frames of `switch_window` that must name the new gesture")
    switch_confidence: float = Field(0.6, ge=0, le=1, description="mean confidence (0..1) of those votes")
    release_window: int = Field(8, ge=1, description="frames in the window to let a held gesture go (no hand)")
    release_votes: int = Field(7, ge=1, description="frames of `release_window` that must be None")


class RenderConfig(_Frozen):
    """Synthetic silhouettes (see `hsi.vision.render`)."""

    size: int = Field(240, description="side (px) of the rendered square silhouette")
    supersample: int = Field(2, ge=1, description="drawing resolution multiplier (anti-aliased edges)")
    scale: tuple[float, float] = Field((0.8, 1.25), description="hand size range (1 = a typical dataset hand)")
    rotate_deg: float = Field(15.0, ge=0, description="max tilt (degrees) of the hand either way")
    edge_noise: float = Field(0.5, ge=0, le=1, description="probability of ragged edges on a frame")


class ViewConfig(_Frozen):
    """One robot's forward camera looking at the operator's hand (`hsi.vision.view`): by default
    the Raspberry Pi camera v2 of a TurtleBot3 Burger (62.2 x 48.8 degrees), read at 160 x 120 px."""

    width: int = Field(160, ge=8, description="px, width of the robot's camera frame")
    height: int = Field(120, ge=8, description="px, height of the robot's camera frame")
    fov_deg: float = Field(62.2, gt=0, lt=180, description="degrees, horizontal field of view (Pi camera v2: 62.2)")
    range_m: float = Field(5.0, gt=0, description="m, nothing farther than this is seen (the hand is specks)")
    min_range_m: float = Field(0.2, ge=0, description="m, nothing nearer than this is seen (the hand covers the "
                               "lens; the Pi camera v2 is out of focus long before)")
    hand_size_m: float = Field(0.25, gt=0, description="m, physical height of the region the canonical hand frame "
                               "shows (its width scales with it: the frame's aspect is kept)")
    blur_px_per_m: float = Field(0.6, ge=0, description="px/m, Gaussian blur sigma per metre of distance "
                                 "(defocus, motion and compression together)")
    noise: float = Field(0.01, ge=0, le=1, description="salt and pepper: Binomial(pixels, noise) pixels drawn "
                         "with replacement, each set to black or white (about this share (0..1) of the frame)")
    roll_deg: float = Field(3.0, ge=0, description="degrees, standard deviation of the camera's random roll, "
                            "drawn per frame (the robot rocks as it drives)")
    min_aspect: float = Field(0.15, gt=0, le=1, description="floor (0..1) of the horizontal foreshortening: seen "
                              "exactly edge-on a hand is still a sliver, not a line")
    occluder_radius_m: float = Field(0.105, ge=0, description="m, radius of another robot's disc that blocks the "
                                     "line of sight (the Burger's footprint)")
    camera_height_m: float = Field(0.0, ge=0, description="m, the camera's height above the floor")
    occluder_height_m: float = Field(0.0, ge=0, description="m, the top of another robot (what can hide the hand)")
    hand_height_m: float | None = Field(None, gt=0, description="m, the hand's height above the floor; None: the flat "
                                        "world, any robot on the sight line hides the hand")
    sensor_width: int | None = Field(None, ge=8, description="px: the frame is a crop of width x height around the hand "
                                     "(a hand detector's region of interest) of a sensor this wide, the hand filling "
                                     "`roi_fill` of its height at most, at the sensor's resolution; None: the whole view")
    roi_fill: float = Field(0.8, gt=0, le=1, description="the hand's share (0..1) of a crop's height when the sensor "
                            "resolves it fully (sensor_width set)")
