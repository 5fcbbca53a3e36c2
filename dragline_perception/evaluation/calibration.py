"""Score calibration: per-class Platt scaling fitted on validation detections (numpy only).

A detection's calibrated score is the probability that it is a true positive of its class
(:func:`confusion.match_detections`'s first pass: assigned to an object of its own class at
IoU ``>= iou_threshold``). Raw sigmoid scores are not comparable across classes: a formation
texture at 0.1 is more often a duplicate than a person at 0.1. After calibration one score
threshold cuts every class at the same probability of being right.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.evaluation.confusion import match_detections

__all__ = ["fit_platt", "true_positive_flags"]


def true_positive_flags(
    ground_truth: Sequence[ImageAnnotation],
    detections: Sequence[ImageDetections],
    iou_threshold: float = 0.5,
) -> list[np.ndarray]:
    """Per image, ``(M,)`` bool: the detection is assigned to an object of its own class."""
    flags = []
    for truth, found in zip(ground_truth, detections, strict=True):
        assigned = match_detections(
            truth.boxes, found.boxes, found.scores, iou_threshold, truth.labels, found.labels
        )
        hit = np.zeros(len(found), dtype=bool)
        for label, index in zip(truth.labels, assigned, strict=True):
            if index >= 0 and found.labels[index] == label:
                hit[index] = True
        flags.append(hit)
    return flags


def _fit_one(logits: np.ndarray, hits: np.ndarray, ridge: float, steps: int = 50):
    """Newton's method on the logistic log-likelihood of ``sigmoid(a x + b)``, with a ridge
    pulling ``(a, b)`` towards the identity ``(1, 0)``."""
    params = np.array([1.0, 0.0])
    prior = np.array([1.0, 0.0])
    design = np.stack([logits, np.ones_like(logits)], axis=1)
    for _ in range(steps):
        p = 1.0 / (1.0 + np.exp(-(design @ params)))
        gradient = design.T @ (p - hits) + ridge * (params - prior)
        hessian = (design * (p * (1 - p))[:, None]).T @ design + ridge * np.eye(2)
        step = np.linalg.solve(hessian, gradient)
        params = params - step
        if np.abs(step).max() < 1e-9:
            break
    return params


def fit_platt(
    detections: Sequence[ImageDetections],
    hits: Sequence[np.ndarray],
    num_classes: int,
    ridge: float = 1.0,
    min_slope: float = 0.05,
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Per-class ``(slopes, intercepts)`` of ``sigmoid(slope * logit(score) + intercept)``.

    Args:
        detections: validation detections with raw sigmoid scores, cut at a low threshold
            (post-processing's 0.01) so the fit sees the scores a threshold will cut.
        hits: :func:`true_positive_flags` of the same detections.
        num_classes: ``C``; a class with no detection keeps the identity ``(1, 0)``.
        ridge: strength of the pull towards the identity (in detections; tiny beside the
            thousands a class has on 1,000 scenes).
        min_slope: slopes are kept at least this, so the order within a class never flips.
    """
    scores = np.concatenate([d.scores for d in detections]) if detections else np.zeros(0)
    labels = np.concatenate([d.labels for d in detections]) if detections else np.zeros(0)
    flags = np.concatenate(list(hits)).astype(np.float64) if hits else np.zeros(0)
    clipped = np.clip(scores, 1e-7, 1 - 1e-7)
    logits = np.log(clipped / (1 - clipped))
    slopes, intercepts = [], []
    for label in range(num_classes):
        members = labels == label
        if not members.any():
            slopes.append(1.0)
            intercepts.append(0.0)
            continue
        slope, intercept = _fit_one(logits[members], flags[members], ridge)
        slopes.append(float(max(slope, min_slope)))
        intercepts.append(float(intercept))
    return tuple(slopes), tuple(intercepts)
