"""SqueezeNet 1.1 in plain torch (Iandola et al. 2016, "SqueezeNet: AlexNet-level accuracy with
50x fewer parameters"; the 1.1 layout from the authors' v1.1 release, as in torchvision).

One greyscale input channel, seven classes (`hsi.GESTURES`). `ModelConfig` selects the variant:
plain SqueezeNet 1.1 (`ModelConfig.squeezenet11()`) or the shipped one (BatchNorm after every
convolution, half width, 80 px input, no ReLU on the logits). `fuse_batchnorm()` folds the
BatchNorms into the convolutions for inference.
"""

from __future__ import annotations

import torch
from torch import nn

from hsi.vision.config import ModelConfig


def _conv(cin: int, cout: int, k: int, *, stride: int = 1, padding: int = 0, bn: bool) -> nn.Sequential:
    """Conv -> (BatchNorm) -> ReLU."""
    layers: list[nn.Module] = [nn.Conv2d(cin, cout, k, stride=stride, padding=padding, bias=not bn)]
    if bn:
        layers.append(nn.BatchNorm2d(cout))
    layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class Fire(nn.Module):
    """squeeze 1x1 -> (expand 1x1 ‖ expand 3x3), concatenated on channels."""

    def __init__(self, cin: int, squeeze: int, expand1: int, expand3: int, *, bn: bool) -> None:
        super().__init__()
        self.squeeze = _conv(cin, squeeze, 1, bn=bn)
        self.expand1 = _conv(squeeze, expand1, 1, bn=bn)
        self.expand3 = _conv(squeeze, expand3, 3, padding=1, bn=bn)
        self.out_channels = expand1 + expand3

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, cin, H, W)
        s = self.squeeze(x)  # (B, squeeze, H, W)
        return torch.cat([self.expand1(s), self.expand3(s)], dim=1)  # (B, e1 + e3, H, W)


class SqueezeNet(nn.Module):
    """SqueezeNet 1.1: conv/2 -> pool -> 2 Fire -> pool -> 2 Fire -> pool -> 4 Fire -> conv 1x1 -> GAP."""

    def __init__(self, cfg: ModelConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = cfg or ModelConfig()
        bn = cfg.batch_norm

        def c(n: int) -> int:  # channel count scaled by the width multiplier
            return max(8, int(round(n * cfg.width)))

        # (squeeze, expand) of the eight Fire modules of SqueezeNet 1.1
        plan = [(16, 64), (16, 64), (32, 128), (32, 128), (48, 192), (48, 192), (64, 256), (64, 256)]
        fires: list[Fire] = []
        cin = c(64)
        for sq, ex in plan:
            fires.append(Fire(cin, c(sq), c(ex), c(ex), bn=bn))
            cin = fires[-1].out_channels
        pool = lambda: nn.MaxPool2d(3, stride=2, ceil_mode=True)  # noqa: E731
        self.features = nn.Sequential(
            _conv(1, c(64), 3, stride=2, bn=bn),  # (B, 1, S, S) -> (B, 64w, S/2, S/2)
            pool(),  # -> S/4
            fires[0], fires[1],  # -> (B, 128w, S/4, S/4)
            pool(),  # -> S/8
            fires[2], fires[3],  # -> (B, 256w, S/8, S/8)
            pool(),  # -> S/16
            fires[4], fires[5], fires[6], fires[7],  # -> (B, 512w, S/16, S/16)
        )
        head: list[nn.Module] = [nn.Dropout(cfg.dropout), nn.Conv2d(cin, cfg.num_classes, 1)]
        if cfg.final_relu:
            head.append(nn.ReLU(inplace=True))
        self.classifier = nn.Sequential(*head)
        self._init_weights()

    def _init_weights(self) -> None:
        final = self.classifier[1]
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                if m is final:
                    nn.init.normal_(m.weight, mean=0.0, std=0.01)
                else:
                    nn.init.kaiming_uniform_(m.weight)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # (B, 1, S, S) in [0, 1]
        x = self.features(x)  # (B, 512w, S/16, S/16)
        x = self.classifier(x)  # (B, 7, S/16, S/16)
        return x.mean(dim=(2, 3))  # (B, 7) logits


def build_model(cfg: ModelConfig | None = None) -> SqueezeNet:
    return SqueezeNet(cfg)


@torch.no_grad()
def fuse_batchnorm(model: SqueezeNet) -> SqueezeNet:
    """Fold each Conv -> BatchNorm pair into one Conv with bias (inference only, in place)."""
    for seq in [m for m in model.modules() if isinstance(m, nn.Sequential)]:
        mods = list(seq)
        for i in range(len(mods) - 1):
            conv, bn = mods[i], mods[i + 1]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)  # (C,)
                bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
                conv.weight.mul_(scale[:, None, None, None])
                conv.bias = nn.Parameter((bias - bn.running_mean) * scale + bn.bias)
                seq[i + 1] = nn.Identity()
    return model


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
