"""Post-processing: one score threshold (``>=``), class-agnostic merging, calibration."""

import math

import numpy as np
import pytest
import torch

from dragline_perception.data.annotations import ImageDetections
from dragline_perception.detection.box_coding import BoxCoder
from dragline_perception.detection.boxes import corners_to_centres
from dragline_perception.detection.postprocess import (
    PostprocessSettings,
    ScoreCalibration,
    merge_across_classes,
    postprocess,
    postprocess_with_alternatives,
)

CODER = BoxCoder((10.0, 10.0, 5.0, 5.0))


def logit(p: float) -> float:
    return math.log(p / (1 - p))


def raw(anchors_xyxy, scores):
    """Head outputs that decode exactly to the anchors, with the given ``(A, C)`` scores."""
    anchors = corners_to_centres(torch.tensor(anchors_xyxy, dtype=torch.float32))
    codes = torch.zeros(1, len(anchors), 4)
    logits = torch.tensor([[[logit(p) for p in row] for row in scores]], dtype=torch.float32)
    return codes, logits, anchors


# one object seen as class 0 (0.9) and, on nearly the same box, class 1 (0.3); a second
# object elsewhere as class 2 (0.6)
BOXES = [[0.10, 0.10, 0.50, 0.50], [0.11, 0.10, 0.50, 0.51], [0.60, 0.60, 0.90, 0.90]]
SCORES = [[0.9, 0.001, 0.001], [0.001, 0.3, 0.001], [0.001, 0.001, 0.6]]


def test_merging_keeps_the_top_class_and_the_other_as_alternative():
    codes, logits, anchors = raw(BOXES, SCORES)
    settings = PostprocessSettings(score_threshold=0.05, merge_iou_threshold=0.7)
    (result,) = postprocess_with_alternatives(codes, logits, anchors, CODER, settings)
    assert result.labels.tolist() == [0, 2]
    assert result.scores.tolist() == pytest.approx([0.9, 0.6], abs=1e-6)
    ((label, score),) = result.alternatives[0]
    assert label == 1 and score == pytest.approx(0.3, abs=1e-6)
    assert result.alternatives[1] == ()
    # off (the default): per-class NMS keeps both boxes on the first object
    (unmerged,) = postprocess_with_alternatives(
        codes, logits, anchors, CODER, PostprocessSettings(score_threshold=0.05)
    )
    assert sorted(unmerged.labels.tolist()) == [0, 1, 2]


def test_merging_leaves_boxes_on_different_objects():
    boxes = torch.tensor([[0.1, 0.1, 0.5, 0.5], [0.3, 0.3, 0.7, 0.7], [0.6, 0.6, 0.9, 0.9]])
    scores = torch.tensor([0.9, 0.8, 0.7])
    labels = torch.tensor([0, 1, 2])
    kept, alternatives = merge_across_classes(boxes, scores, labels, 0.7)
    assert kept.tolist() == [0, 1, 2]
    assert alternatives == [[], [], []]


def test_merging_spares_a_confident_second_object():
    boxes = torch.tensor(BOXES[:2])
    labels = torch.tensor([0, 1])
    kept, _ = merge_across_classes(boxes, torch.tensor([0.9, 0.8]), labels, 0.7, max_score=0.5)
    assert kept.tolist() == [0, 1]
    kept, alternatives = merge_across_classes(
        boxes, torch.tensor([0.9, 0.3]), labels, 0.7, max_score=0.5
    )
    assert kept.tolist() == [0] and alternatives[0][0][0] == 1


def test_merge_threshold_is_inclusive():
    boxes = torch.tensor([[0.0, 0.0, 1.0, 0.5], [0.0, 0.0, 1.0, 0.25]])  # IoU exactly 0.5
    kept, _ = merge_across_classes(boxes, torch.tensor([0.9, 0.2]), torch.tensor([0, 1]), 0.5)
    assert kept.tolist() == [0]


def test_score_threshold_is_inclusive_everywhere():
    """A detection scoring exactly the threshold is kept by post-processing and by
    ``ImageDetections.above`` (and so by the evaluation, which cuts with it)."""
    value = float(torch.sigmoid(torch.tensor(logit(0.25))))  # the float32 score itself
    codes, logits, anchors = raw([[0.1, 0.1, 0.5, 0.5]], [[0.25]])
    ((boxes, scores, labels),) = postprocess(
        codes, logits, anchors, CODER, PostprocessSettings(score_threshold=value)
    )
    assert scores.tolist() == [pytest.approx(value)]
    above = ImageDetections(np.array([[1.0, 1, 5, 5]]), np.array([value]), np.array([0]))
    assert len(above.above(value)) == 1
    ((_, higher, _),) = postprocess(
        codes, logits, anchors, CODER, PostprocessSettings(score_threshold=value + 1e-6)
    )
    assert len(higher) == 0


def test_post_processing_at_a_threshold_is_the_low_floor_cut_there():
    """One threshold: post-processing at t gives the detections at or above t of
    post-processing at the 0.01 floor, so a node's ``score_threshold`` can be applied in
    either place."""
    generator = torch.Generator().manual_seed(0)
    corners = torch.rand(60, 2, generator=generator) * 0.6
    sizes = 0.1 + torch.rand(60, 2, generator=generator) * 0.3
    anchors = corners_to_centres(torch.cat([corners, corners + sizes], dim=1))
    codes = torch.randn(1, 60, 4, generator=generator) * 0.3
    logits = torch.randn(1, 60, 4, generator=generator) * 2
    floor = PostprocessSettings(score_threshold=0.01, merge_iou_threshold=0.7)
    ((fb, fs, fl),) = postprocess(codes, logits, anchors, CODER, floor)
    for threshold in (0.05, 0.3, 0.5):
        ((b, s, labels),) = postprocess(codes, logits, anchors, CODER, floor.at(threshold))
        keep = fs >= threshold
        assert torch.equal(b, fb[keep]) and torch.equal(s, fs[keep])
        assert torch.equal(labels, fl[keep])


def test_settings_validate_and_at_replaces_only_the_threshold():
    settings = PostprocessSettings(nms_iou_threshold=0.5, merge_iou_threshold=0.8)
    moved = settings.at(0.4)
    assert moved.score_threshold == 0.4
    assert moved.nms_iou_threshold == 0.5 and moved.merge_iou_threshold == 0.8
    with pytest.raises(ValueError, match="score_threshold"):
        PostprocessSettings(score_threshold=1.5)
    with pytest.raises(ValueError, match="merge_iou_threshold"):
        PostprocessSettings(merge_iou_threshold=0.0)


def test_calibration_rescales_per_class_and_round_trips():
    calibration = ScoreCalibration((1.0, 2.0), (0.0, -1.0))
    logits = torch.tensor([[0.5, 0.5]])
    expected = torch.sigmoid(torch.tensor([[0.5, 2.0 * 0.5 - 1.0]]))
    assert torch.allclose(calibration.scores(logits), expected)
    assert ScoreCalibration.from_dict(calibration.to_dict()) == calibration
    with pytest.raises(ValueError, match="slopes"):
        ScoreCalibration((0.0, 1.0), (0.0, 0.0))
    codes, raw_logits, anchors = raw(BOXES, SCORES)
    settings = PostprocessSettings(
        score_threshold=0.05, calibration=ScoreCalibration((1.0, 1.0, 1.0), (0.0, 0.0, -5.0))
    )
    ((_, scores, labels),) = postprocess(codes, raw_logits, anchors, CODER, settings)
    assert 2 not in labels.tolist()  # class 2's 0.6 calibrated to about 0.01
