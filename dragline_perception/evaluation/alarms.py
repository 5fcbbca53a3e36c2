"""Alarm precision: what an operator sees when duplicates on one object are one alarm.

At the safety operating point (a detection rate of 99 %) the score threshold is so low that
most kept detections are second and third boxes on real objects: the same object read as
two classes, or a shifted box of its own class. Per-class NMS does not remove them (their
overlap with the best box is below its 0.6). An alarm groups them: detections are grouped
class-agnostically (:func:`dragline_perception.core.boxes.group_overlapping`, greedy by score,
IoU ``>= group_iou`` with the group's lead box); the lead gives the alarm's class and
score, the other members are its alternatives, each keeping its box and class.

Counting, per image, on the detections at or above the score threshold:

- Objects are assigned to detections exactly as :func:`confusion.confusion_matrix` assigns
  them (:func:`confusion.match_detections`, one object per detection), so the **detection
  rate is the confusion matrix's**: grouping hides no box, it only decides which boxes are
  one alarm.
- An alarm is **right** when one of its members is assigned to an object of the member's own
  class (a true positive of the confusion matrix); **false** when none is, including when its
  members are assigned only to objects of other classes (the operator was told the wrong
  thing). An alarm without a true positive that has a member on a difficult object is not
  counted, as the confusion matrix counts a detection on a difficult object nowhere.
- Precision of a class: right alarms led by that class / alarms led by that class; the mean
  is over the classes present in the ground truth, a present class that leads no alarm
  counting 0 (:attr:`ConfusionResult.mean_precision`'s rule).

Two counts say what grouping costs: alarms right on more than one object (one alarm where
per-class detections would have given two), and objects whose assigned detection is an
alternative rather than the lead (the alarm's class is another object's).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dragline_perception.core.boxes import group_overlapping
from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.detection.classes import CLASS_NAMES
from dragline_perception.evaluation._common import check_inputs, check_iou_threshold, plain
from dragline_perception.evaluation.confusion import match_detections

__all__ = ["AlarmResult", "alarm_precision"]


@dataclass(frozen=True)
class AlarmResult:
    """Alarms at one score threshold.

    Attributes:
        class_names: ``C`` names.
        alarms: ``(C,)`` counted alarms by lead class.
        right: ``(C,)`` of those, alarms with a member that is a true positive.
        present: ``(C,)`` bool, classes with a counted ground-truth object.
        detections: kept detections counted (members of counted alarms).
        alarms_on_several_objects: right alarms with true positives on two or more objects.
        objects_by_alternative: objects whose true positive is an alarm's alternative.
        group_iou, iou_threshold, score_threshold: the settings used.
    """

    class_names: tuple[str, ...]
    alarms: np.ndarray
    right: np.ndarray
    present: np.ndarray
    detections: int
    alarms_on_several_objects: int
    objects_by_alternative: int
    group_iou: float
    iou_threshold: float
    score_threshold: float

    @property
    def precision(self) -> np.ndarray:
        """``(C,)`` right / alarms by lead class; NaN where a class leads no alarm."""
        out = np.full(len(self.class_names), np.nan)
        np.divide(self.right, self.alarms, out=out, where=self.alarms > 0)
        return out

    @property
    def mean_precision(self) -> float:
        """Mean over present classes; a present class leading no alarm counts 0."""
        if not self.present.any():
            return float("nan")
        return float(np.mean(np.nan_to_num(self.precision[self.present], nan=0.0)))

    def as_dict(self) -> dict:
        return {
            "group_iou": self.group_iou,
            "score_threshold": self.score_threshold,
            "alarms": int(self.alarms.sum()),
            "detections": int(self.detections),
            "mean_precision": plain(self.mean_precision),
            "pooled_precision": plain(self.right.sum() / max(int(self.alarms.sum()), 1)),
            "alarms_on_several_objects": int(self.alarms_on_several_objects),
            "objects_by_alternative": int(self.objects_by_alternative),
            "by_class": {
                name: {"alarms": int(self.alarms[i]), "precision": plain(self.precision[i])}
                for i, name in enumerate(self.class_names)
                if self.present[i]
            },
        }


def alarm_precision(
    ground_truth: Sequence[ImageAnnotation],
    detections: Sequence[ImageDetections],
    score_threshold: float,
    group_iou: float,
    iou_threshold: float = 0.5,
    count_difficult: bool = False,
    class_names: Sequence[str] = CLASS_NAMES,
) -> AlarmResult:
    """Group each image's detections at or above ``score_threshold`` into alarms and count
    them (rules in the module docstring). ``count_difficult`` as for ``confusion_matrix``."""
    class_names = tuple(class_names)
    num_classes = len(class_names)
    check_inputs(ground_truth, detections, num_classes)
    check_iou_threshold(iou_threshold)
    alarms = np.zeros(num_classes, dtype=np.int64)
    right = np.zeros(num_classes, dtype=np.int64)
    present = np.zeros(num_classes, dtype=bool)
    counted_detections = several = by_alternative = 0
    for truth, found in zip(ground_truth, detections, strict=True):
        kept = found.above(score_threshold)
        assigned = match_detections(
            truth.boxes, kept.boxes, kept.scores, iou_threshold, truth.labels, kept.labels
        )
        lead = group_overlapping(kept.boxes, kept.scores, group_iou)
        true_positive = np.zeros(len(kept), dtype=bool)
        on_difficult = np.zeros(len(kept), dtype=bool)
        for label, detection, difficult in zip(
            truth.labels, assigned, truth.difficult, strict=True
        ):
            if difficult and not count_difficult:
                if detection >= 0:
                    on_difficult[detection] = True
                continue
            present[label] = True
            if detection >= 0 and kept.labels[detection] == label:
                true_positive[detection] = True
                by_alternative += int(lead[detection] != detection)
        for group in np.unique(lead):
            members = lead == group
            hits = int(true_positive[members].sum())
            if hits == 0 and on_difficult[members].any():
                continue  # on a difficult object only: counted nowhere, as in the confusion
            alarms[kept.labels[group]] += 1
            counted_detections += int(members.sum())
            if hits:
                right[kept.labels[group]] += 1
                several += int(hits > 1)
    return AlarmResult(
        class_names, alarms, right, present, counted_detections, several, by_alternative,
        float(group_iou), float(iou_threshold), float(score_threshold),
    )  # fmt: skip
