"""The SSD objective of thesis eq. 4.23, with sigmoid scores as in Tables 4.2-4.3.

``L = (w_conf * L_conf + alpha * L_loc) / N`` where ``N`` is the number of positive anchors:

- ``L_conf``: weighted sigmoid cross-entropy summed over classes, over the positives and the
  negatives kept by hard-negative mining (:func:`hard_negative_mask`). A negative's target is
  all zeros (no background column; Table 4.3's score converter is the sigmoid).
- ``L_loc``: smooth-L1 between predicted and target box codes (:mod:`box_coding`), positives
  only.

The printed 4.23 uses a softmax over classes (4.24); the configuration the thesis trained
(Table 4.2 "weighted_sigmoid") uses per-class sigmoids, which is what is implemented.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

__all__ = ["LossTerms", "hard_negative_mask", "ssd_loss"]


@dataclass(frozen=True)
class LossTerms:
    """The loss and its parts, each already divided by the number of positives."""

    total: torch.Tensor
    classification: torch.Tensor
    localization: torch.Tensor
    num_positives: int


def hard_negative_mask(
    negative_loss: torch.Tensor,
    negatives: torch.Tensor,
    num_positives: torch.Tensor,
    negatives_per_positive: float = 3.0,
    min_negatives: int = 0,
) -> torch.Tensor:
    """Per image, keep the negatives with the highest classification loss.

    Args:
        negative_loss: ``(B, A)`` classification loss of each anchor (any value at positives).
        negatives: ``(B, A)`` bool, anchors that are background.
        num_positives: ``(B,)`` positives per image.
        negatives_per_positive: at most this many negatives per positive (SSD's 3:1).
        min_negatives: at least this many per image (when it has that many negatives).

    Returns:
        ``(B, A)`` bool mask of the kept negatives.
    """
    loss = negative_loss.detach().masked_fill(~negatives, float("-inf"))
    order = loss.argsort(dim=1, descending=True)
    rank = order.argsort(dim=1)
    quota = torch.clamp(
        (num_positives.to(torch.float32) * negatives_per_positive).floor().to(torch.int64),
        min=min_negatives,
    )
    quota = torch.minimum(quota, negatives.sum(dim=1))
    return (rank < quota[:, None]) & negatives


def ssd_loss(
    class_logits: torch.Tensor,
    box_codes: torch.Tensor,
    target_labels: torch.Tensor,
    target_codes: torch.Tensor,
    localization_weight: float = 1.0,
    classification_weight: float = 1.0,
    negatives_per_positive: float = 3.0,
    min_negatives: int = 0,
) -> LossTerms:
    """Eq. 4.23 over a batch.

    Args:
        class_logits: ``(B, A, C)`` raw class scores.
        box_codes: ``(B, A, 4)`` predicted box codes.
        target_labels: ``(B, A)`` int64: the class id of a positive, ``-1`` background,
            ``-2`` ignored (see :mod:`matching`).
        target_codes: ``(B, A, 4)`` encoded ground truth (only read at positives).
        localization_weight: alpha of eq. 4.23 (Table 4.3: 1.0).
        classification_weight: Table 4.3's classification weight (1.0).
    """
    num_classes = class_logits.shape[-1]
    positives = target_labels >= 0
    negatives = target_labels == -1
    one_hot = F.one_hot(target_labels.clamp(min=0), num_classes).to(class_logits.dtype)
    one_hot = one_hot * positives[..., None]
    per_anchor = F.binary_cross_entropy_with_logits(class_logits, one_hot, reduction="none").sum(-1)
    num_pos_per_image = positives.sum(dim=1)
    kept_negatives = hard_negative_mask(
        per_anchor, negatives, num_pos_per_image, negatives_per_positive, min_negatives
    )
    num_pos = int(num_pos_per_image.sum())
    normaliser = max(num_pos, 1)
    classification = per_anchor[positives | kept_negatives].sum() / normaliser
    loc = F.smooth_l1_loss(box_codes[positives], target_codes[positives], reduction="sum")
    localization = loc / normaliser
    total = classification_weight * classification + localization_weight * localization
    return LossTerms(total, classification, localization, num_pos)
