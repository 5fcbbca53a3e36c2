"""Pairwise box overlaps in numpy: intersection, IoU and IoA (no torch).

Boxes are ``(xmin, ymin, xmax, ymax)`` in continuous coordinates (pixels, or normalized by
the image size): a box covers ``[xmin, xmax) x [ymin, ymax)`` and its area is
``(xmax - xmin) * (ymax - ymin)``, with no VOC-devkit ``+1``. The stereo matcher scores
left/right pairs with :func:`pairwise_iou` (thesis eq. 4.19); evaluation scores detections
against ground truth with the same functions.
"""

from __future__ import annotations

import numpy as np

from dragline_perception.errors import PerceptionError

__all__ = [
    "BoxError",
    "box_area",
    "group_overlapping",
    "pairwise_intersection",
    "pairwise_ioa",
    "pairwise_iou",
]


class BoxError(PerceptionError, ValueError):
    """An array that is not ``(N, 4)`` xyxy boxes."""


def _as_boxes(boxes: np.ndarray, name: str) -> np.ndarray:
    array = np.asarray(boxes, dtype=np.float64)
    if array.size == 0:
        return array.reshape(0, 4)
    if array.ndim != 2 or array.shape[1] != 4:
        raise BoxError(f"{name} must have shape (N, 4) xyxy, got {array.shape}")
    return array


def box_area(boxes: np.ndarray) -> np.ndarray:
    """``(N,)`` areas of ``(N, 4)`` xyxy boxes; inverted boxes give 0."""
    boxes = _as_boxes(boxes, "boxes")
    widths = np.clip(boxes[:, 2] - boxes[:, 0], 0.0, None)
    heights = np.clip(boxes[:, 3] - boxes[:, 1], 0.0, None)
    return widths * heights


def pairwise_intersection(boxes_a: np.ndarray, boxes_b: np.ndarray) -> np.ndarray:
    """``(N, M)`` intersection areas of ``(N, 4)`` and ``(M, 4)`` xyxy boxes."""
    boxes_a = _as_boxes(boxes_a, "boxes_a")
    boxes_b = _as_boxes(boxes_b, "boxes_b")
    top_left = np.maximum(boxes_a[:, None, :2], boxes_b[None, :, :2])
    bottom_right = np.minimum(boxes_a[:, None, 2:], boxes_b[None, :, 2:])
    sides = np.clip(bottom_right - top_left, 0.0, None)
    return sides[..., 0] * sides[..., 1]


def _safe_divide(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    """Elementwise ``numerator / denominator``, 0 where the denominator is 0."""
    out = np.zeros_like(numerator)
    np.divide(numerator, denominator, out=out, where=denominator > 0)
    return out


def pairwise_iou(boxes_a: np.ndarray, boxes_b: np.ndarray) -> np.ndarray:
    """``(N, M)`` intersection over union of ``(N, 4)`` and ``(M, 4)`` xyxy boxes, in [0, 1].

    A pair whose union is empty (two degenerate boxes) scores 0. Either input may be empty.
    """
    intersection = pairwise_intersection(boxes_a, boxes_b)
    union = box_area(boxes_a)[:, None] + box_area(boxes_b)[None, :] - intersection
    return _safe_divide(intersection, union)


def pairwise_ioa(anchors: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """``(N, M)`` intersection over the area of the **first** argument's box, in [0, 1].

    ``result[i, j] = |anchors[i] & boxes[j]| / |anchors[i]|``: the fraction of anchor ``i``
    covered by box ``j``, so the result is not symmetric. A degenerate anchor scores 0.
    """
    intersection = pairwise_intersection(anchors, boxes)
    return _safe_divide(
        intersection, np.broadcast_to(box_area(anchors)[:, None], intersection.shape)
    )


def group_overlapping(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Class-agnostic grouping of boxes on one object: per box, the index of its group's lead.

    Greedy by descending score (ties keep input order): the best box not yet in a group
    leads a new one and takes in every lower-scoring box not yet in a group whose IoU with
    it is ``>= iou_threshold``, whatever their classes. The same rule as
    :func:`dragline_perception.detection.postprocess.merge_across_classes` (with no score
    cap), which keeps only the leads; here every member keeps its box, so a member that lies
    on a neighbouring object still shows it. A box's group depends only on the boxes scoring
    above it, so cutting the boxes at any score threshold leaves the groups of those kept.

    Args:
        boxes: ``(N, 4)`` xyxy; scores: ``(N,)``.
        iou_threshold: in (0, 1].

    Returns:
        ``(N,)`` int64: the index (into ``boxes``) of each box's group lead; a lead is its own.
    """
    if not 0 < iou_threshold <= 1:
        raise ValueError(f"iou_threshold must be in (0, 1], got {iou_threshold}")
    boxes = _as_boxes(boxes, "boxes")
    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    if len(scores) != len(boxes):
        raise BoxError(f"{len(boxes)} boxes but {len(scores)} scores")
    lead = np.full(len(boxes), -1, dtype=np.int64)
    if len(boxes) == 0:
        return lead
    order = np.argsort(-scores, kind="stable")
    overlaps = pairwise_iou(boxes, boxes) >= iou_threshold
    for index in order:
        if lead[index] >= 0:
            continue
        members = overlaps[index] & (lead < 0)
        members[index] = True
        lead[members] = index
    return lead
