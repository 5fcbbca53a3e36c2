"""Box coding of thesis eqs. 4.25-4.26: ground truth relative to an anchor, and back.

``t_cx = (g_cx - d_cx) / d_w``, ``t_cy = (g_cy - d_cy) / d_h``, ``t_w = log(g_w / d_w)``,
``t_h = log(g_h / d_h)``, each then multiplied by a scale factor. The TensorFlow Object
Detection API's SSD configs (which the thesis used) scale by (10, 10, 5, 5), which keeps the
regression targets near unit variance; ``scale_factors=(1, 1, 1, 1)`` is 4.25-4.26 as printed.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["BoxCoder"]

# exp() of a decoded log-size is capped at this so that a wild prediction cannot overflow.
_MAX_LOG_SIZE = 4.135  # log(1000 / 16), as torchvision caps it


class BoxCoder:
    """Encode cxcywh boxes against cxcywh anchors and decode predictions back."""

    def __init__(self, scale_factors: Sequence[float] = (10.0, 10.0, 5.0, 5.0)) -> None:
        if len(scale_factors) != 4 or any(s <= 0 for s in scale_factors):
            raise ValueError(f"scale_factors must be 4 positive numbers, got {scale_factors}")
        self.scale_factors = tuple(float(s) for s in scale_factors)

    def encode(self, boxes: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
        """``(..., 4)`` cxcywh boxes and anchors -> ``(..., 4)`` regression targets."""
        sx, sy, sw, sh = self.scale_factors
        tiny = 1e-8
        return torch.stack(
            (
                sx * (boxes[..., 0] - anchors[..., 0]) / anchors[..., 2],
                sy * (boxes[..., 1] - anchors[..., 1]) / anchors[..., 3],
                sw * torch.log(boxes[..., 2].clamp(min=tiny) / anchors[..., 2]),
                sh * torch.log(boxes[..., 3].clamp(min=tiny) / anchors[..., 3]),
            ),
            dim=-1,
        )

    def decode(self, codes: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
        """Inverse of :meth:`encode`: ``(..., 4)`` codes -> ``(..., 4)`` cxcywh boxes."""
        sx, sy, sw, sh = self.scale_factors
        return torch.stack(
            (
                codes[..., 0] / sx * anchors[..., 2] + anchors[..., 0],
                codes[..., 1] / sy * anchors[..., 3] + anchors[..., 1],
                torch.exp((codes[..., 2] / sw).clamp(max=_MAX_LOG_SIZE)) * anchors[..., 2],
                torch.exp((codes[..., 3] / sh).clamp(max=_MAX_LOG_SIZE)) * anchors[..., 3],
            ),
            dim=-1,
        )
