"""The confusion matrix of thesis Figure 4.16, with an "Undetected" column (numpy only).

Rows are the true class of each ground-truth object, columns the predicted class or
"Undetected"; from it come per-class accuracy (the thesis averages 82.6%), detection rate
(25 of 288 objects undetected: 91.3%) and per-class precision and recall.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.detection.classes import CLASS_NAMES
from dragline_perception.evaluation._common import check_inputs, check_iou_threshold, plain, ratio
from dragline_perception.evaluation.box_ops import pairwise_iou

__all__ = [
    "SIZE_BINS",
    "UNDETECTED",
    "ConfusionResult",
    "confusion_matrix",
    "detection_rate_by_size",
    "match_detections",
]

UNDETECTED = "Undetected"


def match_detections(
    truth_boxes: np.ndarray,
    detection_boxes: np.ndarray,
    detection_scores: np.ndarray,
    iou_threshold: float = 0.5,
    truth_labels: np.ndarray | None = None,
    detection_labels: np.ndarray | None = None,
) -> np.ndarray:
    """One-to-one assignment of one image's detections to its objects, greedy by score.

    Without labels: detections are taken in descending score order (ties keep input order);
    each claims the still-unclaimed object it overlaps most, if that IoU is
    ``>= iou_threshold``.

    With labels (what :func:`confusion_matrix` uses), two passes of that rule: first each
    detection may claim only objects of its own class (the VOC rule for a true positive), then
    the detections still free claim the objects still free of any class (the confusion
    matrix's off-diagonal cells). So a correct detection is never lost to a neighbour it
    happens to overlap more: a drill standing on a formation, whose box overlaps the
    formation's box more than its own, still detects the drill.

    Args:
        truth_boxes: ``(N, 4)`` pixel xyxy ground-truth boxes.
        detection_boxes: ``(M, 4)`` pixel xyxy, already cut at the score threshold.
        detection_scores: ``(M,)``.
        truth_labels, detection_labels: ``(N,)`` and ``(M,)`` class ids, both or neither.

    Returns:
        ``(N,)`` int64: the detection index assigned to each object, ``-1`` if none.
    """
    if (truth_labels is None) != (detection_labels is None):
        raise ValueError("give both truth_labels and detection_labels, or neither")
    iou = pairwise_iou(detection_boxes, truth_boxes)
    assigned = np.full(iou.shape[1], -1, dtype=np.int64)
    order = np.argsort(-np.asarray(detection_scores, dtype=np.float64), kind="stable")
    passes = [np.ones_like(iou, dtype=bool)]
    if truth_labels is not None:
        same_class = np.asarray(detection_labels)[:, None] == np.asarray(truth_labels)[None, :]
        passes.insert(0, same_class)
    used = np.zeros(iou.shape[0], dtype=bool)
    for allowed in passes:
        for index in order:
            if used[index]:
                continue
            candidates = allowed[index] & (iou[index] >= iou_threshold) & (assigned < 0)
            if candidates.any():
                assigned[int(np.argmax(np.where(candidates, iou[index], -1.0)))] = index
                used[index] = True
    return assigned


@dataclass(frozen=True)
class ConfusionResult:
    """Figure 4.16: true class (rows) against predicted class or Undetected (columns).

    Attributes:
        class_names: ``C`` names, index = class id.
        matrix: ``(C, C + 1)`` int64 counts of ground-truth objects; column ``C`` is
            "Undetected".
        num_detections: ``(C,)`` int64 detections of each class at or above the score
            threshold (the precision denominator).
        iou_threshold, score_threshold: the settings used.
    """

    class_names: tuple[str, ...]
    matrix: np.ndarray
    num_detections: np.ndarray
    iou_threshold: float
    score_threshold: float

    @property
    def column_names(self) -> tuple[str, ...]:
        """The ``C + 1`` column labels: the classes, then ``"Undetected"``."""
        return (*self.class_names, UNDETECTED)

    @property
    def num_ground_truth(self) -> np.ndarray:
        """``(C,)`` ground-truth objects per class (row totals)."""
        return self.matrix.sum(axis=1)

    @property
    def true_positives(self) -> np.ndarray:
        """``(C,)`` objects detected with their own class (the diagonal)."""
        return np.diagonal(self.matrix[:, : len(self.class_names)]).copy()

    @property
    def present(self) -> np.ndarray:
        """``(C,)`` bool: classes with at least one ground-truth object."""
        return self.num_ground_truth > 0

    @property
    def num_objects(self) -> int:
        return int(self.matrix.sum())

    @property
    def num_undetected(self) -> int:
        return int(self.matrix[:, -1].sum())

    @property
    def class_accuracy(self) -> np.ndarray:
        """``(C,)`` diagonal / row total (Undetected included): Figure 4.16's last column.

        The same number as :attr:`recall`; the thesis calls it "Model Accuracy".
        """
        return ratio(self.true_positives, self.num_ground_truth)

    @property
    def mean_class_accuracy(self) -> float:
        """Mean class accuracy over present classes: the thesis's "Average: 82.6"."""
        return float(np.mean(self.class_accuracy[self.present])) if self.present.any() else np.nan

    @property
    def accuracy(self) -> float:
        """Correctly classified objects / all objects."""
        return float(ratio(self.true_positives.sum(), self.num_objects))

    @property
    def detection_rate(self) -> float:
        """1 - undetected / all objects: the thesis's 91.3% (25 of 288 undetected)."""
        return float(1.0 - ratio(self.num_undetected, self.num_objects))

    @property
    def class_detection_rate(self) -> np.ndarray:
        """``(C,)`` objects of the class detected (as any class) / objects of the class;
        ``nan`` for an absent class. Where :attr:`detection_rate` is every class together."""
        return ratio(self.num_ground_truth - self.matrix[:, -1], self.num_ground_truth)

    @property
    def precision(self) -> np.ndarray:
        """``(C,)`` TP / detections of the class; ``nan`` for a class never predicted."""
        return ratio(self.true_positives, self.num_detections)

    @property
    def recall(self) -> np.ndarray:
        """``(C,)`` TP / ground-truth objects of the class; ``nan`` for an absent class."""
        return ratio(self.true_positives, self.num_ground_truth)

    @property
    def mean_precision(self) -> float:
        """Mean precision over present classes; a present class never predicted counts 0."""
        values = np.nan_to_num(self.precision[self.present], nan=0.0)
        return float(np.mean(values)) if values.size else np.nan

    @property
    def mean_recall(self) -> float:
        """Mean recall over present classes."""
        return float(np.mean(self.recall[self.present])) if self.present.any() else np.nan

    def as_dict(self) -> dict:
        """Plain-number summary for JSON: settings, overall rates, matrix and per-class rates."""
        per_class = {
            name: {
                "num_ground_truth": int(self.num_ground_truth[index]),
                "num_detections": int(self.num_detections[index]),
                "true_positives": int(self.true_positives[index]),
                "accuracy": plain(self.class_accuracy[index]),
                "detection_rate": plain(self.class_detection_rate[index]),
                "precision": plain(self.precision[index]),
                "recall": plain(self.recall[index]),
            }
            for index, name in enumerate(self.class_names)
        }
        return {
            "iou_threshold": float(self.iou_threshold),
            "score_threshold": float(self.score_threshold),
            "num_objects": self.num_objects,
            "num_undetected": self.num_undetected,
            "accuracy": plain(self.accuracy),
            "mean_class_accuracy": plain(self.mean_class_accuracy),
            "detection_rate": plain(self.detection_rate),
            "mean_precision": plain(self.mean_precision),
            "mean_recall": plain(self.mean_recall),
            "columns": list(self.column_names),
            "matrix": self.matrix.astype(int).tolist(),
            "classes": per_class,
        }


def confusion_matrix(
    ground_truth: Sequence[ImageAnnotation],
    detections: Sequence[ImageDetections],
    iou_threshold: float = 0.5,
    score_threshold: float = 0.5,
    count_difficult: bool = True,
    class_names: Sequence[str] = CLASS_NAMES,
) -> ConfusionResult:
    """Figure 4.16 with an "Undetected" column, from per-image ground truth and detections.

    Rule, per image: keep detections with score ``>= score_threshold``; assign them to
    ground-truth objects one-to-one, greedy by score (:func:`match_detections` with labels):
    first each object gets the highest-scoring detection of its own class overlapping it at
    IoU ``>= iou_threshold`` that a higher-scoring one did not claim first, then the objects
    left over are matched the same way to the detections left over, of any class. The
    object's row is its true class; its column is the assigned detection's label, or
    Undetected if none. A TP is a detection assigned to an object of its own class; a kept
    detection assigned to nothing, or to another class, lowers that class's precision.

    Args:
        ground_truth, detections: ``I`` paired images, as for :func:`voc_map`.
        iou_threshold: IoU an assignment needs.
        score_threshold: lowest kept score.
        count_difficult: count "difficult" objects like the others (the thesis counts all
            test cases). If False they still absorb detections but appear in no row, and
            detections assigned to them count in no precision.
        class_names: the label map; ids are indices.
    """
    class_names = tuple(class_names)
    num_classes = len(class_names)
    check_inputs(ground_truth, detections, num_classes)
    check_iou_threshold(iou_threshold)
    matrix = np.zeros((num_classes, num_classes + 1), dtype=np.int64)
    num_detections = np.zeros(num_classes, dtype=np.int64)
    for truth, found in zip(ground_truth, detections, strict=True):
        kept = found.above(score_threshold)
        assigned = match_detections(
            truth.boxes, kept.boxes, kept.scores, iou_threshold, truth.labels, kept.labels
        )
        counted = np.ones(len(kept), dtype=bool)
        for row, detection, difficult in zip(truth.labels, assigned, truth.difficult, strict=True):
            if difficult and not count_difficult:
                if detection >= 0:
                    counted[detection] = False
                continue
            column = num_classes if detection < 0 else kept.labels[detection]
            matrix[row, column] += 1
        num_detections += np.bincount(kept.labels[counted], minlength=num_classes)
    return ConfusionResult(class_names, matrix, num_detections, iou_threshold, score_threshold)


#: COCO's object-size bins, on the square root of the box area (px): small < 32, large >= 96.
SIZE_BINS = (("small", 0.0, 32.0), ("medium", 32.0, 96.0), ("large", 96.0, float("inf")))


def detection_rate_by_size(
    ground_truth: Sequence[ImageAnnotation],
    detections: Sequence[ImageDetections],
    iou_threshold: float = 0.5,
    score_threshold: float = 0.5,
    bins=SIZE_BINS,
    class_names: Sequence[str] = CLASS_NAMES,
) -> dict[str, dict[str, float]]:
    """Detection rate per object size (the same assignment as
    :func:`confusion_matrix`, difficult objects left out).

    Args:
        bins: ``(name, low, high)`` on sqrt(box area) in pixels, low inclusive; COCO's by
            default.

    Returns:
        ``{name: {"objects": n, "detected": d, "rate": d / n (None if n = 0: strict JSON)}}``.
    """
    check_inputs(ground_truth, detections, len(class_names))
    check_iou_threshold(iou_threshold)
    sides, found = [], []
    for truth, image_detections in zip(ground_truth, detections, strict=True):
        kept = image_detections.above(score_threshold)
        assigned = match_detections(
            truth.boxes, kept.boxes, kept.scores, iou_threshold, truth.labels, kept.labels
        )
        keep = ~truth.difficult
        widths = truth.boxes[:, 2] - truth.boxes[:, 0]
        heights = truth.boxes[:, 3] - truth.boxes[:, 1]
        sides.append(np.sqrt(np.clip(widths * heights, 0.0, None))[keep])
        found.append((assigned >= 0)[keep])
    side = np.concatenate(sides) if sides else np.zeros(0)
    hit = np.concatenate(found) if found else np.zeros(0, dtype=bool)
    out = {}
    for name, low, high in bins:
        inside = (side >= low) & (side < high)
        n, d = int(inside.sum()), int(hit[inside].sum())
        out[name] = {"objects": n, "detected": d, "rate": plain(ratio(d, n))}
    return out
