"""Anchor-to-object matching (thesis Table 4.2: IoU or IoA similarity, thresholds 0.5).

Each anchor takes the object it overlaps most. Similarity ``>= match_threshold`` makes it a
positive for that object; ``< unmatched_threshold`` a negative (background); in between (only
when the thresholds differ) it is ignored by the loss. Every object is then also given its
single best anchor even if that similarity is below the threshold, so that no object goes
untrained ("force match", as the TF Object Detection API's SSD configs do).
"""

from __future__ import annotations

from typing import Literal

import torch

from dragline_perception.detection.boxes import box_ioa, box_iou, centres_to_corners

__all__ = ["BACKGROUND", "IGNORED", "Matcher"]

BACKGROUND = -1  # anchor matched to no object: a negative
IGNORED = -2  # anchor between the thresholds: excluded from the classification loss

Similarity = Literal["iou", "ioa"]


class Matcher:
    """Match anchors to ground-truth boxes by IoU or IoA."""

    def __init__(
        self,
        similarity: Similarity = "iou",
        match_threshold: float = 0.5,
        unmatched_threshold: float = 0.5,
        force_match: bool = True,
    ) -> None:
        if similarity not in ("iou", "ioa"):
            raise ValueError(f"similarity must be 'iou' or 'ioa', got {similarity!r}")
        if not 0 <= unmatched_threshold <= match_threshold <= 1:
            raise ValueError(
                "need 0 <= unmatched_threshold <= match_threshold <= 1, got "
                f"{unmatched_threshold}, {match_threshold}"
            )
        self.similarity = similarity
        self.match_threshold = match_threshold
        self.unmatched_threshold = unmatched_threshold
        self.force_match = force_match

    def similarity_matrix(self, gt_corners: torch.Tensor, anchor_corners: torch.Tensor):
        """``(G, 4), (A, 4)`` xyxy -> ``(G, A)`` similarity."""
        if self.similarity == "iou":
            return box_iou(gt_corners, anchor_corners)
        return box_ioa(gt_corners, anchor_corners)

    def __call__(self, gt_boxes: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
        """Per anchor, the index of its object, or :data:`BACKGROUND` / :data:`IGNORED`.

        ``gt_boxes`` ``(G, 4)`` normalized xyxy; ``anchors`` ``(A, 4)`` normalized cxcywh.
        Returns ``(A,)`` int64.
        """
        num_anchors = anchors.shape[0]
        if gt_boxes.numel() == 0:
            return torch.full((num_anchors,), BACKGROUND, dtype=torch.int64)
        sim = self.similarity_matrix(gt_boxes, centres_to_corners(anchors))  # (G, A)
        best_sim, best_gt = sim.max(dim=0)
        matches = best_gt.clone()
        matches[best_sim < self.match_threshold] = IGNORED
        matches[best_sim < self.unmatched_threshold] = BACKGROUND
        if self.force_match:
            best_anchor = sim.argmax(dim=1)  # (G,)
            matches[best_anchor] = torch.arange(len(best_anchor), dtype=torch.int64)
        return matches
