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
    """Frame -> binary silhouette -> model input (paper, Section III-A)."""

    dataset_shape: tuple[int, int] = Field(
        (576, 640), description="(height, width) px of the dataset's frames, which get `dataset_crop`"
    )
    dataset_crop: int = Field(570, description="side (px) of the centre square cut from a dataset frame")
    silhouette_size: int = Field(240, description="side (px) of the square silhouette after cropping")
    blur_kernel: int = Field(5, description="Gaussian blur kernel side (px, odd) before thresholding")
    threshold: int | None = Field(
        None, ge=0, le=255, description="fixed binary threshold (0..255); None = Otsu's threshold"
    )
    min_threshold: int = Field(
        64, ge=0, le=255, description="floor (0..255) under Otsu's threshold, so that a dark, noisy, "
        "handless frame thresholds to black instead of to noise"
    )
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
    """Random augmentations applied to 240 px training silhouettes (one draw per sample)."""

    dihedral_p: float = Field(
        0.25, ge=0, le=1, description="probability of one of the paper's rotations (rot90 cw/ccw, upside "
        "down); the mirror is drawn separately with probability 0.5"
    )
    scale: tuple[float, float] = Field((0.6, 1.25), description="hand scale factor range")
    shift: float = Field(0.2, ge=0, description="max translation as a fraction of the image side")
    rotate_deg: float = Field(15.0, ge=0, description="max in-plane rotation (degrees) either way")
    morph_p: float = Field(0.5, ge=0, le=1, description="probability of dilating or eroding (finger width)")
    morph_max_px: int = Field(6, ge=0, description="largest dilate/erode kernel at 240 px")
    ragged_p: float = Field(0.3, ge=0, le=1, description="probability of ragged edges and holes")
    wrist_cut_p: float = Field(0.3, ge=0, le=1, description="probability of cutting the arm at a random height")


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
    epochs: int = Field(30, ge=1)
    samples_per_epoch: int | None = Field(
        4000, ge=1, description="training samples drawn per epoch (real, rendered and None together); "
        "None = one pass over the paper's 8-fold augmented training set"
    )
    rendered_fraction: float = Field(0.25, ge=0, lt=1, description="share of rendered silhouettes per epoch")
    none_fraction: float = Field(0.08, ge=0, lt=1, description="share of generated None images per epoch")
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
        )

    @classmethod
    def squeezenet11(cls) -> TrainConfig:
        """The fast recipe on plain SqueezeNet 1.1 (the comparison the issue asks for)."""
        return cls(name="squeezenet11", model=ModelConfig.squeezenet11())

    @classmethod
    def no_user_augment(cls) -> TrainConfig:
        """Ablation: the fast recipe without the second-user augmentations (mirror and the paper's
        rotations only), to judge their value on held-out blocks."""
        return cls(name="no-user-augment", augment=AugmentConfig(
            scale=(1.0, 1.0), shift=0.0, rotate_deg=0.0, morph_p=0.0, ragged_p=0.0, wrist_cut_p=0.0))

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


class FilterConfig(_Frozen):
    """Temporal filter over per-frame predictions (replaces the paper's 0.5 s throttle)."""

    window: int = Field(5, ge=1, description="frames in the sliding window (5 frames = 167 ms at 30 fps)")
    min_votes: int = Field(4, ge=1, description="frames of the window that must name the same label")
    min_confidence: float = Field(0.5, ge=0, le=1, description="mean confidence (0..1) of those votes")


class RenderConfig(_Frozen):
    """Synthetic silhouettes (see `hsi.vision.render`)."""

    size: int = Field(240, description="side (px) of the rendered square silhouette")
    supersample: int = Field(2, ge=1, description="drawing resolution multiplier (anti-aliased edges)")
    scale: tuple[float, float] = Field((0.8, 1.25), description="hand size range (1 = a typical dataset hand)")
    rotate_deg: float = Field(15.0, ge=0, description="max tilt (degrees) of the hand either way")
    edge_noise: float = Field(0.5, ge=0, le=1, description="probability of ragged edges on a frame")
