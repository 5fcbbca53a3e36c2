"""Matcher, NMS and the SSD loss against hand-computed cases."""

import pytest
import torch

from dragline_perception.detection.boxes import batched_nms, box_ioa, box_iou, nms
from dragline_perception.detection.losses import hard_negative_mask, ssd_loss
from dragline_perception.detection.matching import BACKGROUND, IGNORED, Matcher


def test_iou_and_ioa_by_hand():
    a = torch.tensor([[0.0, 0.0, 2.0, 2.0]])
    b = torch.tensor([[1.0, 1.0, 3.0, 3.0], [0.0, 0.0, 1.0, 1.0], [5.0, 5.0, 6.0, 6.0]])
    # intersections 1, 1, 0; unions 7, 4, 5
    assert torch.allclose(box_iou(a, b), torch.tensor([[1 / 7, 1 / 4, 0.0]]))
    # IoA divides by the second box's area: 4, 1, 1
    assert torch.allclose(box_ioa(a, b), torch.tensor([[1 / 4, 1.0, 0.0]]))


def test_matcher_thresholds_and_force_match():
    # anchors in cxcywh; gt in xyxy
    anchors = torch.tensor(
        [
            [0.25, 0.25, 0.5, 0.5],  # exactly the gt: IoU 1
            [0.3, 0.25, 0.5, 0.5],  # shifted by 0.05: IoU 0.45/0.55 = 0.818
            [0.75, 0.75, 0.5, 0.5],  # disjoint: background
        ]
    )
    gt = torch.tensor([[0.0, 0.0, 0.5, 0.5]])
    assert Matcher("iou", 0.5, 0.5)(gt, anchors).tolist() == [0, 0, BACKGROUND]
    # thresholds 0.9 / 0.5: the shifted anchor falls between -> ignored
    assert Matcher("iou", 0.9, 0.5)(gt, anchors).tolist() == [0, IGNORED, BACKGROUND]
    # a tiny gt overlapping no anchor at 0.5 still gets its best anchor (force match)
    tiny = torch.tensor([[0.7, 0.7, 0.75, 0.75]])
    assert Matcher("iou")(tiny, anchors).tolist() == [BACKGROUND, BACKGROUND, 0]
    assert Matcher("iou", force_match=False)(tiny, anchors).tolist() == [BACKGROUND] * 3


def test_ioa_matcher_matches_anchor_inside_big_object():
    anchors = torch.tensor([[0.5, 0.5, 0.1, 0.1]])  # small anchor inside a big object
    gt = torch.tensor([[0.0, 0.0, 1.0, 1.0]])
    assert Matcher("ioa", force_match=False)(gt, anchors).tolist() == [0]  # IoA 1
    assert Matcher("iou", force_match=False)(gt, anchors).tolist() == [BACKGROUND]  # IoU 0.01


def test_empty_ground_truth_is_all_background():
    anchors = torch.rand(5, 4)
    assert Matcher()(torch.zeros(0, 4), anchors).tolist() == [BACKGROUND] * 5


def test_nms_by_hand():
    boxes = torch.tensor(
        [[0.0, 0.0, 1.0, 1.0], [0.0, 0.0, 1.0, 0.9], [0.0, 0.0, 0.5, 1.0], [2.0, 2.0, 3.0, 3.0]]
    )
    scores = torch.tensor([0.9, 0.8, 0.7, 0.6])
    # box1 IoU with box0 = 0.9 > 0.6 -> dropped; box2 IoU with box0 = 0.5 -> kept; box3 kept
    assert nms(boxes, scores, 0.6).tolist() == [0, 2, 3]
    labels = torch.tensor([0, 1, 0, 0])  # box1 now another class: not suppressed
    assert batched_nms(boxes, scores, labels, 0.6).tolist() == [0, 1, 2, 3]
    assert nms(torch.zeros(0, 4), torch.zeros(0), 0.5).tolist() == []


def test_hard_negative_mask_keeps_highest_losses_three_per_positive():
    loss = torch.tensor([[0.1, 5.0, 0.3, 4.0, 0.2, 3.0, 0.05, 2.0]])
    negatives = torch.tensor([[True, False, True, True, True, True, True, True]])
    keep = hard_negative_mask(loss, negatives, torch.tensor([1]), 3.0)
    # one positive -> three negatives with the largest loss: 4.0, 3.0, 2.0 (not the positive 5.0)
    assert keep.tolist() == [[False, False, False, True, False, True, False, True]]
    keep = hard_negative_mask(loss, negatives, torch.tensor([0]), 3.0, min_negatives=2)
    assert keep.sum() == 2


def test_ssd_loss_by_hand():
    # two anchors, two classes: anchor 0 positive of class 1, anchor 1 negative
    logits = torch.tensor([[[0.0, 0.0], [0.0, 0.0]]])
    codes = torch.tensor([[[0.5, 0.0, 0.0, 2.0], [9.0, 9.0, 9.0, 9.0]]])
    labels = torch.tensor([[1, -1]])
    targets = torch.zeros(1, 2, 4)
    terms = ssd_loss(logits, codes, labels, targets, localization_weight=2.0)
    ln2 = torch.log(torch.tensor(2.0))
    # BCE(0 logit) = ln 2 per class; 2 classes x 2 anchors; N = 1
    assert terms.classification == pytest.approx(float(4 * ln2))
    # smooth-L1: 0.5*0.5^2 + (2 - 0.5) = 1.625 (the negative's codes are not counted)
    assert terms.localization == pytest.approx(1.625)
    assert terms.total == pytest.approx(float(4 * ln2) + 2.0 * 1.625)
    assert terms.num_positives == 1
