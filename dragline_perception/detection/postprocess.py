"""From raw head outputs to detections: decode, sigmoid, per-class NMS, top-k (Table 4.3)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dragline_perception.detection.box_coding import BoxCoder
from dragline_perception.detection.boxes import batched_nms, centres_to_corners

__all__ = ["PostprocessSettings", "postprocess"]

# Candidates per class entering NMS; far more than survive it at IoU 0.6 on real scenes.
_PRE_NMS_PER_CLASS = 200


@dataclass(frozen=True)
class PostprocessSettings:
    score_threshold: float = 0.01
    nms_iou_threshold: float = 0.6
    max_detections: int = 100
    max_detections_per_class: int = 100


def postprocess(
    box_codes: torch.Tensor,
    class_logits: torch.Tensor,
    anchors: torch.Tensor,
    coder: BoxCoder,
    settings: PostprocessSettings,
) -> list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
    """Per image ``(boxes (K, 4) normalized xyxy clipped to [0, 1], scores (K,), labels (K,))``.

    ``box_codes`` ``(B, A, 4)``, ``class_logits`` ``(B, A, C)``, ``anchors`` ``(A, 4)`` cxcywh.
    Detections are sorted by descending score.
    """
    boxes_all = centres_to_corners(coder.decode(box_codes, anchors)).clamp(0.0, 1.0)
    scores_all = torch.sigmoid(class_logits)
    num_classes = class_logits.shape[-1]
    results = []
    for boxes, scores in zip(boxes_all, scores_all, strict=True):
        k = min(_PRE_NMS_PER_CLASS, scores.shape[0])
        top_scores, top_anchor = scores.topk(k, dim=0)  # (k, C)
        labels = torch.arange(num_classes).expand(k, num_classes)
        keep = top_scores > settings.score_threshold
        cand_scores = top_scores[keep]
        cand_labels = labels[keep]
        cand_boxes = boxes[top_anchor[keep]]
        wide = (cand_boxes[:, 2] > cand_boxes[:, 0]) & (cand_boxes[:, 3] > cand_boxes[:, 1])
        cand_boxes, cand_scores = cand_boxes[wide], cand_scores[wide]
        cand_labels = cand_labels[wide]
        kept = batched_nms(cand_boxes, cand_scores, cand_labels, settings.nms_iou_threshold)
        kept_labels = cand_labels[kept]
        if settings.max_detections_per_class < settings.max_detections:
            rank_in_class = torch.zeros_like(kept)
            for label in kept_labels.unique():
                members = kept_labels == label
                rank_in_class[members] = torch.arange(int(members.sum()))
            kept = kept[rank_in_class < settings.max_detections_per_class]
        kept = kept[: settings.max_detections]
        results.append((cand_boxes[kept], cand_scores[kept], cand_labels[kept]))
    return results
