"""PASCAL VOC average precision and mAP of DragNet detections (numpy only).

mAP is the standard SSD figure of merit; the thesis (4.5) reports the detector through the
confusion matrix of Figure 4.16 (:mod:`dragline_perception.evaluation.confusion`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.detection.classes import CLASS_NAMES
from dragline_perception.evaluation._common import check_inputs, check_iou_threshold, plain
from dragline_perception.evaluation.box_ops import pairwise_iou
from dragline_perception.evaluation.errors import EvaluationError

__all__ = ["MapResult", "average_precision", "ranked_precision_recall", "voc_map"]


def ranked_precision_recall(
    is_true_positive: Sequence[bool] | np.ndarray, num_positives: int
) -> tuple[np.ndarray, np.ndarray]:
    """Recall and precision after each detection of a list ranked by descending score.

    Args:
        is_true_positive: ``(K,)`` bool, TP (True) or FP (False) for the k-th best detection.
        num_positives: ground-truth objects of the class (non-difficult), ``> 0``.

    Returns:
        ``(recall, precision)``, each ``(K,)`` float64.
    """
    if num_positives <= 0:
        raise EvaluationError(f"recall needs at least one positive, got {num_positives}")
    hits = np.asarray(is_true_positive, dtype=bool).reshape(-1)
    true_positives = np.cumsum(hits)
    false_positives = np.cumsum(~hits)
    recall = true_positives / float(num_positives)
    precision = true_positives / np.maximum(true_positives + false_positives, 1)
    return recall.astype(np.float64), precision.astype(np.float64)


def average_precision(
    recall: np.ndarray, precision: np.ndarray, use_11_point: bool = False
) -> float:
    """Area under the precision envelope of a ranked list (PASCAL VOC).

    Args:
        recall, precision: ``(K,)`` as from :func:`ranked_precision_recall`, recall
            non-decreasing. ``K = 0`` (no detections) gives AP 0.
        use_11_point: VOC2007's mean of the interpolated precision at recall 0, 0.1, ..., 1;
            otherwise VOC2010+'s all-point area. Interpolated precision at recall ``r`` is the
            highest precision at any recall ``>= r`` (0 past the last recall reached).
    """
    recall = np.asarray(recall, dtype=np.float64).reshape(-1)
    precision = np.asarray(precision, dtype=np.float64).reshape(-1)
    if recall.shape != precision.shape:
        raise EvaluationError(f"recall {recall.shape} and precision {precision.shape} differ")
    if recall.size == 0:
        return 0.0
    if use_11_point:
        levels = np.linspace(0.0, 1.0, 11)
        interpolated = [precision[recall >= level - 1e-12].max(initial=0.0) for level in levels]
        return float(np.mean(interpolated))
    recall_steps = np.concatenate(([0.0], recall, [1.0]))
    envelope = np.concatenate(([0.0], precision, [0.0]))
    envelope = np.maximum.accumulate(envelope[::-1])[::-1]
    rises = np.flatnonzero(recall_steps[1:] != recall_steps[:-1])
    return float(np.sum((recall_steps[rises + 1] - recall_steps[rises]) * envelope[rises + 1]))


@dataclass(frozen=True)
class MapResult:
    """Per-class VOC average precision and the mean over classes with ground truth.

    Attributes:
        class_names: ``C`` names, index = class id.
        average_precision: ``(C,)`` float64 AP in [0, 1]; ``nan`` for a class with no
            (non-difficult) ground truth.
        num_ground_truth: ``(C,)`` int64 non-difficult ground-truth objects per class.
        num_detections: ``(C,)`` int64 detections per class (all scores).
        mean_ap: mean of the defined APs; ``nan`` if no class has ground truth.
        iou_threshold: IoU a true positive needs (``>=``).
        use_11_point: whether AP is VOC2007's 11-point variant.
    """

    class_names: tuple[str, ...]
    average_precision: np.ndarray
    num_ground_truth: np.ndarray
    num_detections: np.ndarray
    mean_ap: float
    iou_threshold: float
    use_11_point: bool

    def as_dict(self) -> dict:
        """Plain-number summary for JSON: mAP, settings and, per class, AP and counts."""
        return {
            "mean_ap": plain(self.mean_ap),
            "iou_threshold": float(self.iou_threshold),
            "use_11_point": bool(self.use_11_point),
            "classes": {
                name: {
                    "average_precision": plain(self.average_precision[index]),
                    "num_ground_truth": int(self.num_ground_truth[index]),
                    "num_detections": int(self.num_detections[index]),
                }
                for index, name in enumerate(self.class_names)
            },
        }


def _rank_class(
    ground_truth: Sequence[ImageAnnotation],
    detections: Sequence[ImageDetections],
    label: int,
    iou_threshold: float,
) -> tuple[np.ndarray, int, int]:
    """VOC matching of one class: ``(is_tp (K,), num_positives, num_detections)``.

    ``is_tp`` lists the counted detections in descending score order; those matched to a
    difficult object are left out.
    """
    scores, images, rows, ious = [], [], [], []
    for image, (truth, found) in enumerate(zip(ground_truth, detections, strict=True)):
        mine = found.labels == label
        scores.append(found.scores[mine])
        images.append(np.full(int(mine.sum()), image))
        rows.append(np.arange(int(mine.sum())))
        ious.append(pairwise_iou(found.boxes[mine], truth.boxes[truth.labels == label]))
    all_scores = np.concatenate(scores) if scores else np.zeros(0)
    all_images = np.concatenate(images).astype(np.int64) if images else np.zeros(0, np.int64)
    all_rows = np.concatenate(rows).astype(np.int64) if rows else np.zeros(0, np.int64)
    difficult = [truth.difficult[truth.labels == label] for truth in ground_truth]
    matched = [np.zeros(len(flags), dtype=bool) for flags in difficult]
    outcomes = []
    for k in np.argsort(-all_scores, kind="stable"):
        image, row = all_images[k], all_rows[k]
        overlap = ious[image][row]
        candidates = (overlap >= iou_threshold) & ~matched[image]
        if not candidates.any():
            outcomes.append(False)
            continue
        best = int(np.argmax(np.where(candidates, overlap, -1.0)))
        if difficult[image][best]:
            continue  # VOC: a detection of a difficult object is neither TP nor FP
        matched[image][best] = True
        outcomes.append(True)
    num_positives = int(sum(int((~flags).sum()) for flags in difficult))
    return np.asarray(outcomes, dtype=bool), num_positives, len(all_scores)


def voc_map(
    ground_truth: Sequence[ImageAnnotation],
    detections: Sequence[ImageDetections],
    iou_threshold: float = 0.5,
    use_11_point: bool = False,
    class_names: Sequence[str] = CLASS_NAMES,
) -> MapResult:
    """PASCAL VOC mean average precision of ``detections`` against ``ground_truth``.

    Rule, per class: all detections of the class over all images, in descending score order
    (ties keep input order), are matched greedily; each takes the unmatched ground-truth box
    of the same class in the same image with the highest IoU, provided IoU ``>=
    iou_threshold`` (TP). A detection with no such box is a FP, so a second detection of an
    already-matched object (a duplicate) is a FP. A detection whose best box is "difficult"
    is ignored, and difficult boxes do not count as positives (VOC rule). AP is the area
    under the precision envelope (:func:`average_precision`); mAP averages the classes with
    at least one non-difficult ground-truth object.

    Unlike the VOC devkit, a detection whose best-overlap box is already matched falls back to
    the next unmatched box above the threshold (instead of being a FP), and the threshold is
    inclusive.

    Args:
        ground_truth: ``I`` images.
        detections: ``I`` detection lists, ``detections[i]`` for ``ground_truth[i]``.
        iou_threshold: IoU a match needs, in (0, 1].
        use_11_point: VOC2007 11-point AP instead of the all-point area.
        class_names: the label map; ids are indices.
    """
    class_names = tuple(class_names)
    check_inputs(ground_truth, detections, len(class_names))
    check_iou_threshold(iou_threshold)
    ap = np.full(len(class_names), np.nan)
    positives = np.zeros(len(class_names), dtype=np.int64)
    counts = np.zeros(len(class_names), dtype=np.int64)
    for label in range(len(class_names)):
        hits, positives[label], counts[label] = _rank_class(
            ground_truth, detections, label, iou_threshold
        )
        if positives[label] > 0:
            recall, precision = ranked_precision_recall(hits, int(positives[label]))
            ap[label] = average_precision(recall, precision, use_11_point)
    mean_ap = float(np.mean(ap[positives > 0])) if (positives > 0).any() else float("nan")
    return MapResult(class_names, ap, positives, counts, mean_ap, iou_threshold, use_11_point)
