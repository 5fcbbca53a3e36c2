"""SSD multibox heads: per feature map, one convolution for box codes and one for class scores.

Table 4.2 gives a kernel size of 1. Outputs are flattened to ``(B, A_total, 4)`` and
``(B, A_total, C)`` in the anchor order of :func:`anchors.generate_anchors` (layer, row,
column, anchor).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["MultiboxHead"]


class MultiboxHead(nn.Module):
    """Box and class predictors for each of the feature maps."""

    def __init__(
        self,
        in_channels: Sequence[int],
        anchors_per_cell: int | Sequence[int],
        num_classes: int,
        kernel_size: int = 1,
        class_prior: float = 0.01,
    ) -> None:
        super().__init__()
        pad = kernel_size // 2
        self.num_classes = num_classes
        if isinstance(anchors_per_cell, int):
            anchors_per_cell = [anchors_per_cell] * len(in_channels)
        if len(anchors_per_cell) != len(in_channels):
            raise ValueError(
                f"{len(anchors_per_cell)} anchor counts for {len(in_channels)} feature maps"
            )
        self.anchors_per_cell = tuple(anchors_per_cell)  # per feature map
        self.box_convs = nn.ModuleList(
            nn.Conv2d(c, a * 4, kernel_size, padding=pad)
            for c, a in zip(in_channels, anchors_per_cell, strict=True)
        )
        self.class_convs = nn.ModuleList(
            nn.Conv2d(c, a * num_classes, kernel_size, padding=pad)
            for c, a in zip(in_channels, anchors_per_cell, strict=True)
        )
        # Start every sigmoid score near class_prior, so the first steps are not swamped by
        # the thousands of background anchors (a standard prior for sigmoid detectors).
        bias = -torch.log(torch.tensor((1 - class_prior) / class_prior))
        for conv in self.class_convs:
            nn.init.constant_(conv.bias, float(bias))

    @staticmethod
    def _flatten(x: torch.Tensor, per_anchor: int) -> torch.Tensor:
        batch = x.shape[0]
        return x.permute(0, 2, 3, 1).reshape(batch, -1, per_anchor)

    def forward(self, maps: Sequence[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        boxes = [self._flatten(conv(m), 4) for conv, m in zip(self.box_convs, maps, strict=True)]
        classes = [
            self._flatten(conv(m), self.num_classes)
            for conv, m in zip(self.class_convs, maps, strict=True)
        ]
        return torch.cat(boxes, dim=1), torch.cat(classes, dim=1)
