"""Helpers the metric modules share: input checks and nan-aware ratios."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.evaluation.errors import EvaluationError

__all__ = ["check_inputs", "check_iou_threshold", "plain", "ratio"]


def plain(value: float) -> float | None:
    """A Python float, or ``None`` for ``nan`` (strict JSON has no NaN)."""
    value = float(value)
    return None if np.isnan(value) else value


def ratio(numerator: np.ndarray | float, denominator: np.ndarray | float) -> np.ndarray:
    """Elementwise ``numerator / denominator`` as float64, ``nan`` where the denominator is 0."""
    numerator = np.asarray(numerator, dtype=np.float64)
    denominator = np.asarray(denominator, dtype=np.float64)
    out = np.full(np.broadcast(numerator, denominator).shape, np.nan)
    np.divide(numerator, denominator, out=out, where=denominator > 0)
    return out


def check_inputs(
    ground_truth: Sequence[ImageAnnotation],
    detections: Sequence[ImageDetections],
    num_classes: int,
) -> None:
    """Raise :class:`EvaluationError` unless the lists pair up and every label is a class id."""
    if len(ground_truth) != len(detections):
        raise EvaluationError(
            f"{len(ground_truth)} ground-truth images but {len(detections)} detection lists; "
            "pass one ImageDetections per ImageAnnotation, in the same order"
        )
    for index, (truth, found) in enumerate(zip(ground_truth, detections, strict=True)):
        for what, labels in (("ground truth", truth.labels), ("detections", found.labels)):
            bad = (labels < 0) | (labels >= num_classes)
            if bad.any():
                raise EvaluationError(
                    f"image {index} ({truth.filename}): {what} label {int(labels[bad][0])} "
                    f"is not in 0..{num_classes - 1}"
                )


def check_iou_threshold(iou_threshold: float) -> None:
    """Raise :class:`EvaluationError` unless ``0 < iou_threshold <= 1``."""
    if not 0.0 < iou_threshold <= 1.0:
        raise EvaluationError(
            f"iou_threshold must be in (0, 1], got {iou_threshold}; VOC and Figure 4.16 use 0.5"
        )
