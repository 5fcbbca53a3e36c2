"""Box operations on torch tensors: conversions, IoU / IoA, non-maximum suppression.

Boxes are ``(..., 4)`` tensors, either corner form ``(xmin, ymin, xmax, ymax)`` or centre form
``(cx, cy, w, h)``, in normalized image coordinates unless a function says otherwise. Areas
are ``(xmax - xmin) * (ymax - ymin)`` (continuous coordinates, no "+1").
"""

from __future__ import annotations

import torch

__all__ = [
    "batched_nms",
    "box_area",
    "box_ioa",
    "box_iou",
    "corners_to_centres",
    "centres_to_corners",
    "nms",
]


def corners_to_centres(boxes: torch.Tensor) -> torch.Tensor:
    """``(..., 4)`` xyxy -> ``(..., 4)`` cxcywh."""
    xmin, ymin, xmax, ymax = boxes.unbind(-1)
    return torch.stack(((xmin + xmax) / 2, (ymin + ymax) / 2, xmax - xmin, ymax - ymin), dim=-1)


def centres_to_corners(boxes: torch.Tensor) -> torch.Tensor:
    """``(..., 4)`` cxcywh -> ``(..., 4)`` xyxy."""
    cx, cy, w, h = boxes.unbind(-1)
    return torch.stack((cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2), dim=-1)


def box_area(boxes: torch.Tensor) -> torch.Tensor:
    """``(N, 4)`` xyxy -> ``(N,)`` areas (zero for inverted boxes)."""
    return (boxes[:, 2] - boxes[:, 0]).clamp(min=0) * (boxes[:, 3] - boxes[:, 1]).clamp(min=0)


def _intersection(first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
    top_left = torch.maximum(first[:, None, :2], second[None, :, :2])
    bottom_right = torch.minimum(first[:, None, 2:], second[None, :, 2:])
    size = (bottom_right - top_left).clamp(min=0)
    return size[..., 0] * size[..., 1]


def box_iou(first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
    """Jaccard index (thesis eq. 4.19) of every pair: ``(N, 4), (M, 4) -> (N, M)``."""
    inter = _intersection(first, second)
    union = box_area(first)[:, None] + box_area(second)[None, :] - inter
    return torch.where(union > 0, inter / union.clamp(min=1e-12), torch.zeros_like(inter))


def box_ioa(first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
    """Intersection over the area of the *second* box of each pair: ``(N, M)``.

    With ground truth as ``first`` and anchors as ``second`` this is the TensorFlow Object
    Detection API's IoA similarity (the thesis's "IOA" similarity calculator, Table 5.2): the
    share of the anchor covered by the object.
    """
    inter = _intersection(first, second)
    area = box_area(second)[None, :]
    return torch.where(area > 0, inter / area.clamp(min=1e-12), torch.zeros_like(inter))


def nms(boxes: torch.Tensor, scores: torch.Tensor, iou_threshold: float) -> torch.Tensor:
    """Greedy non-maximum suppression; returns kept indices, highest score first.

    A box is dropped when its IoU with a higher-scoring kept box exceeds ``iou_threshold``.
    ``boxes`` ``(N, 4)`` xyxy, ``scores`` ``(N,)``.
    """
    if boxes.numel() == 0:
        return torch.zeros(0, dtype=torch.int64, device=boxes.device)
    order = torch.argsort(scores, descending=True)
    overlaps = box_iou(boxes[order], boxes[order]) > iou_threshold
    suppressed = torch.zeros(len(order), dtype=torch.bool)
    overlaps_cpu = overlaps.cpu()
    keep: list[int] = []
    for rank in range(len(order)):
        if suppressed[rank]:
            continue
        keep.append(rank)
        suppressed |= overlaps_cpu[rank]
    return order[torch.tensor(keep, dtype=torch.int64, device=boxes.device)]


def batched_nms(
    boxes: torch.Tensor, scores: torch.Tensor, labels: torch.Tensor, iou_threshold: float
) -> torch.Tensor:
    """NMS within each label separately (boxes of different labels never suppress each other).

    Shifts each label's boxes by a distinct offset larger than any coordinate, then runs one
    :func:`nms`, so the suppression is per class at the cost of a single pass.
    """
    if boxes.numel() == 0:
        return torch.zeros(0, dtype=torch.int64, device=boxes.device)
    offset = labels.to(boxes.dtype)[:, None] * (boxes.max() - boxes.min() + 1.0)
    return nms(boxes + offset, scores, iou_threshold)
