"""Alarms: class-agnostic groups of detections on one object (evaluation/alarms.py).

Checked against hand-counted scenes, against the confusion matrix (grouping must not change
the detection rate) and against the torch implementation of the same greedy rule in
post-processing (``merge_across_classes``), an independent code path.
"""

import numpy as np
import pytest
import torch

from dragline_perception.core.boxes import group_overlapping
from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.detection.classes import CLASS_NAMES
from dragline_perception.detection.postprocess import merge_across_classes
from dragline_perception.evaluation.alarms import alarm_precision
from dragline_perception.evaluation.confusion import confusion_matrix

DOZER, LOADER, HUMAN = (CLASS_NAMES.index(name) for name in ("Dozer", "Loader", "Human"))


def _scene():
    """A dozer seen three times (itself, as a loader, shifted), a human seen once, and a
    false box in the sky."""
    truth = ImageAnnotation("a", 200, 200, [[0, 0, 100, 100], [150, 150, 170, 190]],
                            [DOZER, HUMAN])  # fmt: skip
    found = ImageDetections(
        np.array([[0.0, 0, 100, 100], [2, 2, 100, 98], [10, 0, 110, 90],
                  [150, 150, 170, 190], [120, 0, 140, 20]]),
        np.array([0.9, 0.4, 0.3, 0.2, 0.1]),
        np.array([DOZER, LOADER, DOZER, HUMAN, HUMAN]),
    )  # fmt: skip
    return truth, found


def test_duplicates_on_one_object_are_one_alarm():
    truth, found = _scene()
    result = alarm_precision([truth], [found], 0.05, group_iou=0.5)
    assert result.alarms.sum() == 3 and result.detections == 5
    assert result.alarms[DOZER] == 1 and result.right[DOZER] == 1
    # the human's alarm is right, the sky's (led by a human box) is not: 1 of 2
    assert result.alarms[HUMAN] == 2 and result.right[HUMAN] == 1
    assert result.precision[DOZER] == 1.0 and result.precision[HUMAN] == 0.5
    assert result.mean_precision == pytest.approx(0.75)  # present classes: dozer, human
    # per detection, the dozer class had 1 of 2 right and the loader box was false
    confusion = confusion_matrix([truth], [found], 0.5, 0.05, count_difficult=False)
    assert confusion.precision[DOZER] == 0.5 and confusion.precision[LOADER] == 0.0


def test_grouping_does_not_change_the_detection_rate():
    truth, found = _scene()
    for threshold in (0.05, 0.25, 0.5):
        confusion = confusion_matrix([truth], [found], 0.5, threshold, count_difficult=False)
        result = alarm_precision([truth], [found], threshold, group_iou=0.3)
        assert result.present.sum() == int(confusion.present.sum())
        assert result.right.sum() <= confusion.num_objects - confusion.num_undetected


def test_an_alarm_on_two_objects_is_counted_once_and_says_so():
    # a human in front of a dozer, boxes at IoU 0.64: one alarm, two true positives
    truth = ImageAnnotation("b", 100, 100, [[0, 0, 50, 50], [0, 0, 40, 40]], [DOZER, HUMAN])
    found = ImageDetections(np.array([[0.0, 0, 50, 50], [0, 0, 40, 40]]),
                            np.array([0.8, 0.6]), np.array([DOZER, HUMAN]))  # fmt: skip
    result = alarm_precision([truth], [found], 0.5, group_iou=0.5)
    assert result.alarms.sum() == 1 and result.right[DOZER] == 1
    assert result.alarms_on_several_objects == 1 and result.objects_by_alternative == 1
    assert result.mean_precision == 0.5  # the human leads no alarm: its class counts 0
    apart = alarm_precision([truth], [found], 0.5, group_iou=0.7)
    assert apart.alarms.sum() == 2 and apart.mean_precision == 1.0


def test_an_alarm_only_on_a_difficult_object_counts_nowhere():
    truth = ImageAnnotation("c", 100, 100, [[0, 0, 50, 50]], [DOZER], difficult=[True])
    found = ImageDetections(np.array([[0.0, 0, 50, 50]]), np.array([0.9]), np.array([DOZER]))
    result = alarm_precision([truth], [found], 0.5, group_iou=0.5)
    assert result.alarms.sum() == 0 and not result.present.any()
    assert np.isnan(result.mean_precision)


def test_groups_are_merge_across_classes_leads():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 30))
        corner = rng.uniform(0, 80, (n, 2))
        boxes = np.hstack([corner, corner + rng.uniform(5, 40, (n, 2))])
        scores = rng.permutation(n) / n + 0.01  # distinct
        labels = rng.integers(0, 18, n)
        for iou in (0.3, 0.5, 0.7):
            lead = group_overlapping(boxes, scores, iou)
            kept, _ = merge_across_classes(torch.tensor(boxes), torch.tensor(scores),
                                           torch.tensor(labels), iou)  # fmt: skip
            assert sorted(set(lead.tolist())) == sorted(kept.tolist())
            assert all(scores[lead[i]] >= scores[i] for i in range(n))


def test_groups_of_the_boxes_kept_at_a_threshold_are_unchanged():
    rng = np.random.default_rng(4)
    corner = rng.uniform(0, 80, (40, 2))
    boxes = np.hstack([corner, corner + rng.uniform(5, 40, (40, 2))])
    scores = rng.uniform(0, 1, 40)
    lead = group_overlapping(boxes, scores, 0.4)
    keep = np.flatnonzero(scores >= 0.5)
    cut = group_overlapping(boxes[keep], scores[keep], 0.4)
    np.testing.assert_array_equal(keep[cut], lead[keep])


def test_bad_group_iou_is_refused():
    with pytest.raises(ValueError, match="iou_threshold"):
        group_overlapping(np.zeros((1, 4)), np.ones(1), 0.0)
