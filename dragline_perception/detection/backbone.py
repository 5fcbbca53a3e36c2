"""MobileNetV1 feature extractor (Howard et al. 2017; thesis Table 4.1) and SSD extra layers.

A 3x3 convolution with stride 2, then 13 depthwise-separable blocks (3x3 depthwise + 1x1
pointwise, each followed by batch norm and the activation) up to 1024 channels. Channel counts
are ``max(int(c * width_multiplier), min_depth)`` (Table 4.2: min depth 16). Batch norm uses
Table 4.2's decay 0.9997 and epsilon 0.001 by default (torch's ``momentum`` is 1 - decay).

SSD takes two maps from the backbone, after block 11 (stride 16, 512 channels) and block 13
(stride 32, 1024 channels), and adds four extra layers (1x1 bottleneck, then 3x3 stride 2)
of 512, 256, 256 and 128 channels: six maps in all, 19, 10, 5, 3, 2, 1 cells wide at 300 px.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import nn

__all__ = ["MOBILENET_V1_BLOCKS", "MobileNetV1", "SsdExtraLayers", "make_activation", "scaled"]

Activation = Literal["relu6", "relu", "none"]

# (output channels, stride) of the 13 depthwise-separable blocks of Table 4.1.
MOBILENET_V1_BLOCKS: tuple[tuple[int, int], ...] = (
    (64, 1),
    (128, 2),
    (128, 1),
    (256, 2),
    (256, 1),
    (512, 2),
    (512, 1),
    (512, 1),
    (512, 1),
    (512, 1),
    (512, 1),
    (1024, 2),
    (1024, 1),
)
FIRST_CONV_CHANNELS = 32
SSD_TAP_BLOCKS = (11, 13)  # 1-based block indices whose outputs feed the SSD heads
SSD_EXTRA_CHANNELS = (512, 256, 256, 128)


def scaled(channels: int, width_multiplier: float, min_depth: int) -> int:
    """Channel count after the width multiplier, never below ``min_depth``."""
    return max(int(channels * width_multiplier), min_depth)


def make_activation(name: Activation) -> nn.Module:
    """ReLU6 (default), ReLU or identity, the choices of Table 5.2."""
    if name == "relu6":
        return nn.ReLU6(inplace=True)
    if name == "relu":
        return nn.ReLU(inplace=True)
    if name == "none":
        return nn.Identity()
    raise ValueError(f"activation must be 'relu6', 'relu' or 'none', got {name!r}")


def _conv_bn(
    in_ch: int,
    out_ch: int,
    kernel: int,
    stride: int,
    groups: int,
    activation: Activation,
    bn_momentum: float,
    bn_eps: float,
) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(in_ch, out_ch, kernel, stride, kernel // 2, groups=groups, bias=False),
        nn.BatchNorm2d(out_ch, eps=bn_eps, momentum=bn_momentum),
        make_activation(activation),
    )


class MobileNetV1(nn.Module):
    """Returns the two feature maps SSD taps: ``(B, c11, H/16, W/16)``, ``(B, c13, H/32, W/32)``."""

    def __init__(
        self,
        width_multiplier: float = 1.0,
        min_depth: int = 16,
        activation: Activation = "relu6",
        bn_decay: float = 0.9997,
        bn_eps: float = 0.001,
    ) -> None:
        super().__init__()
        momentum = 1.0 - bn_decay
        layers: list[nn.Module] = []
        in_ch = scaled(FIRST_CONV_CHANNELS, width_multiplier, min_depth)
        layers.append(_conv_bn(3, in_ch, 3, 2, 1, activation, momentum, bn_eps))
        for out, stride in MOBILENET_V1_BLOCKS:
            out_ch = scaled(out, width_multiplier, min_depth)
            layers.append(
                nn.Sequential(
                    _conv_bn(in_ch, in_ch, 3, stride, in_ch, activation, momentum, bn_eps),
                    _conv_bn(in_ch, out_ch, 1, 1, 1, activation, momentum, bn_eps),
                )
            )
            in_ch = out_ch
        self.layers = nn.ModuleList(layers)
        self.out_channels = tuple(
            scaled(MOBILENET_V1_BLOCKS[b - 1][0], width_multiplier, min_depth)
            for b in SSD_TAP_BLOCKS
        )

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        taps = []
        x = images
        for index, layer in enumerate(self.layers):  # index 0 is the first conv
            x = layer(x)
            if index in SSD_TAP_BLOCKS:
                taps.append(x)
        return taps


class SsdExtraLayers(nn.Module):
    """Four extra maps after the backbone: 1x1 conv to half depth, then 3x3 stride 2."""

    def __init__(
        self,
        in_channels: int,
        width_multiplier: float = 1.0,
        min_depth: int = 16,
        activation: Activation = "relu6",
        bn_decay: float = 0.9997,
        bn_eps: float = 0.001,
    ) -> None:
        super().__init__()
        momentum = 1.0 - bn_decay
        blocks = []
        channels = []
        in_ch = in_channels
        for depth in SSD_EXTRA_CHANNELS:
            out_ch = scaled(depth, width_multiplier, min_depth)
            mid = scaled(depth // 2, width_multiplier, min_depth)
            blocks.append(
                nn.Sequential(
                    _conv_bn(in_ch, mid, 1, 1, 1, activation, momentum, bn_eps),
                    _conv_bn(mid, out_ch, 3, 2, 1, activation, momentum, bn_eps),
                )
            )
            channels.append(out_ch)
            in_ch = out_ch
        self.blocks = nn.ModuleList(blocks)
        self.out_channels = tuple(channels)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        maps = []
        for block in self.blocks:
            x = block(x)
            maps.append(x)
        return maps
