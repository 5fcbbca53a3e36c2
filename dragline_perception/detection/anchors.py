"""SSD default boxes (anchors) on the six feature maps (Liu et al. 2016; thesis Table 4.2).

Layer k of m = 6 has scale ``s_k = s_min + (s_max - s_min) (k - 1) / (m - 1)`` with
``s_min = 0.2``, ``s_max = 0.95``. At every cell centre ``((i + 0.5) / f, (j + 0.5) / f)`` it
places one box per aspect ratio ``a`` in {1/3, 1/2, 1, 2, 3}, of width ``s_k sqrt(a)`` and height
``s_k / sqrt(a)``, plus one square box of scale ``sqrt(s_k s_{k+1})`` (``s_{m+1} = 1``): six
anchors per cell. Anchors are normalized ``(cx, cy, w, h)``; they are not clipped.

Optionally the lowest layer also gets small boxes, of scale ``small_scale`` (below ``s_min``)
and aspect ratios ``small_ratios``, after its six at every cell. With ``s_min = 0.2`` on a
300 px input the smallest box is 60 px, so an object under about 40 px (a person at range)
reaches IoU 0.5 with no anchor and trains only through the matcher's force match. The TF
Object Detection API's SSD, which the thesis trained, answers this by replacing the lowest
layer's boxes with a 0.1 square and two 0.2 boxes (``reduce_boxes_in_lowest_layer``); adding
them instead keeps every box of Liu et al.'s layout.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

__all__ = ["anchor_scales", "anchors_per_cell", "anchors_per_layer", "generate_anchors"]


def anchor_scales(num_layers: int, min_scale: float, max_scale: float) -> list[float]:
    """The scale ``s_k`` of each layer, followed by 1.0 (for the extra square box of the last)."""
    if num_layers < 1 or not 0 < min_scale <= max_scale <= 1:
        raise ValueError(
            f"need num_layers >= 1 and 0 < min_scale <= max_scale <= 1, got {num_layers}, "
            f"{min_scale}, {max_scale}"
        )
    if num_layers == 1:
        return [min_scale, 1.0]
    step = (max_scale - min_scale) / (num_layers - 1)
    return [min_scale + step * k for k in range(num_layers)] + [1.0]


def anchors_per_cell(aspect_ratios: Sequence[float]) -> int:
    """Anchors at one cell: one per aspect ratio plus the extra square one."""
    return len(aspect_ratios) + 1


def anchors_per_layer(
    num_layers: int, aspect_ratios: Sequence[float], small_ratios: Sequence[float] = ()
) -> list[int]:
    """Anchors at one cell of each layer: the lowest also has one per small ratio."""
    per_cell = anchors_per_cell(aspect_ratios)
    return [per_cell + (len(small_ratios) if layer == 0 else 0) for layer in range(num_layers)]


def generate_anchors(
    feature_map_sizes: Sequence[int],
    aspect_ratios: Sequence[float] = (1 / 3, 0.5, 1.0, 2.0, 3.0),
    min_scale: float = 0.2,
    max_scale: float = 0.95,
    small_scale: float = 0.0,
    small_ratios: Sequence[float] = (),
) -> torch.Tensor:
    """All anchors, ``(sum_k f_k^2 * A_k, 4)`` normalized cxcywh, in head output order.

    Order: layer, then row ``i`` (y), then column ``j`` (x), then the anchor at that cell
    (aspect ratios in the given order, then the extra square box, then on the lowest layer
    the small boxes in ``small_ratios`` order) — the order in which the heads'
    ``(B, A_k*4, f, f)`` outputs are flattened by :mod:`dragline_perception.detection.heads`.
    ``small_ratios`` needs ``0 < small_scale < min_scale``; empty adds nothing.
    """
    if small_ratios and not 0 < small_scale < min_scale:
        raise ValueError(f"small_scale must be in (0, min_scale={min_scale}), got {small_scale}")
    scales = anchor_scales(len(feature_map_sizes), min_scale, max_scale)
    rows = []
    for layer, size in enumerate(feature_map_sizes):
        scale, next_scale = scales[layer], scales[layer + 1]
        shapes = [(scale * math.sqrt(a), scale / math.sqrt(a)) for a in aspect_ratios]
        extra = math.sqrt(scale * next_scale)
        shapes.append((extra, extra))
        if layer == 0:
            shapes += [(small_scale * math.sqrt(a), small_scale / math.sqrt(a))
                       for a in small_ratios]  # fmt: skip
        wh = torch.tensor(shapes, dtype=torch.float32)  # (A, 2)
        centres = (torch.arange(size, dtype=torch.float32) + 0.5) / size
        cy, cx = torch.meshgrid(centres, centres, indexing="ij")
        cells = torch.stack((cx.reshape(-1), cy.reshape(-1)), dim=-1)  # (f*f, 2)
        layer_anchors = torch.cat(
            (
                cells[:, None, :].expand(-1, len(shapes), 2),
                wh[None, :, :].expand(len(cells), -1, 2),
            ),
            dim=-1,
        )
        rows.append(layer_anchors.reshape(-1, 4))
    return torch.cat(rows, dim=0)
