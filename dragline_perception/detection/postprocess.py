"""From raw head outputs to detections: decode, sigmoid (optionally calibrated per class),
per-class NMS, optional class-agnostic merging of boxes on one object, top-k (Table 4.3).

One score threshold: a detection is kept when its score is ``>= score_threshold`` (the same
rule as :meth:`ImageDetections.above` and the evaluation), so post-processing at a threshold
gives exactly the detections at or above it of post-processing at any lower one (up to the
``max_detections`` cut). Callers that run at an operating threshold (the node, bag replay)
pass it in :class:`PostprocessSettings`; evaluation post-processes once at a low threshold
and cuts at each operating point.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch

from dragline_perception.detection.box_coding import BoxCoder
from dragline_perception.detection.boxes import batched_nms, box_iou, centres_to_corners

__all__ = [
    "PostprocessResult",
    "PostprocessSettings",
    "ScoreCalibration",
    "merge_across_classes",
    "postprocess",
    "postprocess_with_alternatives",
]

# Candidates per class entering NMS; far more than survive it at IoU 0.6 on real scenes.
_PRE_NMS_PER_CLASS = 200


@dataclass(frozen=True)
class ScoreCalibration:
    """Per-class Platt scaling: ``score = sigmoid(slope[c] * logit + intercept[c])``.

    Fitted on validation scenes (:func:`dragline_perception.evaluation.calibration.fit_platt`)
    so that a score is the probability that the detection is a true positive of its class;
    then one threshold cuts every class at the same probability. Slopes are positive, so the
    order within a class (and so per-class NMS) is unchanged.
    """

    slopes: tuple[float, ...]
    intercepts: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "slopes", tuple(float(v) for v in self.slopes))
        object.__setattr__(self, "intercepts", tuple(float(v) for v in self.intercepts))
        if len(self.slopes) != len(self.intercepts):
            raise ValueError("ScoreCalibration needs one slope and one intercept per class")
        if not all(v > 0 for v in self.slopes):
            raise ValueError(f"ScoreCalibration slopes must be > 0, got {self.slopes}")

    def scores(self, class_logits: torch.Tensor) -> torch.Tensor:
        """``(..., C)`` logits -> ``(..., C)`` calibrated scores."""
        if class_logits.shape[-1] != len(self.slopes):
            raise ValueError(
                f"ScoreCalibration has {len(self.slopes)} classes, logits have "
                f"{class_logits.shape[-1]}"
            )
        slopes = torch.tensor(self.slopes, dtype=class_logits.dtype)
        intercepts = torch.tensor(self.intercepts, dtype=class_logits.dtype)
        return torch.sigmoid(class_logits * slopes + intercepts)

    def to_dict(self) -> dict[str, list[float]]:
        return {"slopes": list(self.slopes), "intercepts": list(self.intercepts)}

    @classmethod
    def from_dict(cls, data: dict) -> ScoreCalibration:
        """From :meth:`to_dict`'s form (as stored in ``models/model_card.json``)."""
        return cls(tuple(data["slopes"]), tuple(data["intercepts"]))


@dataclass(frozen=True)
class PostprocessSettings:
    """Post-processing knobs.

    Attributes:
        score_threshold: a candidate is kept when its score is ``>= score_threshold``.
        nms_iou_threshold: per-class NMS drops a box whose IoU with a better box of its class
            exceeds this (Table 4.3: 0.6).
        max_detections, max_detections_per_class: top-k after merging (Table 4.3: 100, 100).
        merge_iou_threshold: class-agnostic merging after per-class NMS: a box whose IoU with
            a better box of another class is ``>=`` this, and whose score is below
            ``merge_max_score``, is folded into that box, its class and score kept as an
            alternative (:func:`merge_across_classes`). None (the default): off, the
            thesis's per-class NMS only. On the bundled model's validation scenes merging
            lowered the safety operating point's precision (real objects of different classes
            overlap at IoU 0.75-0.92 in the synthetic scenes); see ``models/MODEL_CARD.md``.
        calibration: per-class score calibration, or None (raw sigmoid scores).
    """

    score_threshold: float = 0.01
    nms_iou_threshold: float = 0.6
    max_detections: int = 100
    max_detections_per_class: int = 100
    merge_iou_threshold: float | None = None
    merge_max_score: float = 1.0
    calibration: ScoreCalibration | None = None

    def __post_init__(self) -> None:
        if not 0 <= self.score_threshold <= 1:
            raise ValueError(f"score_threshold must be in [0, 1], got {self.score_threshold}")
        if not 0 < self.nms_iou_threshold <= 1:
            raise ValueError(f"nms_iou_threshold must be in (0, 1], got {self.nms_iou_threshold}")
        if self.merge_iou_threshold is not None and not 0 < self.merge_iou_threshold <= 1:
            raise ValueError(
                f"merge_iou_threshold must be in (0, 1] or None, got {self.merge_iou_threshold}"
            )
        if not 0 < self.merge_max_score <= 1:
            raise ValueError(f"merge_max_score must be in (0, 1], got {self.merge_max_score}")
        if self.max_detections < 1 or self.max_detections_per_class < 1:
            raise ValueError("max_detections and max_detections_per_class must be >= 1")

    def at(self, score_threshold: float) -> PostprocessSettings:
        """These settings with another score threshold (e.g. a node's operating point)."""
        return replace(self, score_threshold=float(score_threshold))


@dataclass(frozen=True)
class PostprocessResult:
    """One image's detections, sorted by descending score.

    Attributes:
        boxes: ``(K, 4)`` normalized xyxy clipped to [0, 1].
        scores: ``(K,)``.
        labels: ``(K,)`` int64 class ids.
        alternatives: per detection, the ``(class id, score)`` of the other classes whose
            boxes were merged into it, best first (empty when nothing was merged).
    """

    boxes: torch.Tensor
    scores: torch.Tensor
    labels: torch.Tensor
    alternatives: tuple[tuple[tuple[int, float], ...], ...]


def merge_across_classes(
    boxes: torch.Tensor,
    scores: torch.Tensor,
    labels: torch.Tensor,
    iou_threshold: float,
    max_score: float = 1.0,
) -> tuple[torch.Tensor, list[list[tuple[int, float]]]]:
    """Class-agnostic suppression of boxes on the same object.

    Greedy by score: each box not yet merged absorbs every lower-scoring box whose IoU with
    it is ``>= iou_threshold``, whatever its class, if its score is below ``max_score`` (one
    scoring at least that is taken as another object, not a duplicate). Per-class NMS has
    already thinned each class, so what this removes is one object seen as two classes (a
    formation texture read as its neighbour, a dozer as a loader).

    Args:
        boxes: ``(N, 4)`` xyxy; scores ``(N,)``; labels ``(N,)``.

    Returns:
        ``(kept indices, highest score first; per kept box, the (label, score) of the best
        box of each other class merged into it, best first)``.
    """
    if boxes.numel() == 0:
        return torch.zeros(0, dtype=torch.int64), []
    order = torch.argsort(scores, descending=True)
    overlaps = (box_iou(boxes[order], boxes[order]) >= iou_threshold).cpu()
    overlaps &= (scores[order] < max_score).cpu()[None, :]
    merged = torch.zeros(len(order), dtype=torch.bool)
    keep: list[int] = []
    alternatives: list[list[tuple[int, float]]] = []
    for rank in range(len(order)):
        if merged[rank]:
            continue
        absorbed = overlaps[rank] & ~merged
        absorbed[: rank + 1] = False
        merged |= absorbed
        top = int(labels[order[rank]])
        best: dict[int, float] = {}
        for other in order[absorbed].tolist():
            label = int(labels[other])
            if label != top and label not in best:
                best[label] = float(scores[other])  # ``order`` is by score: first is best
        keep.append(rank)
        alternatives.append(list(best.items()))
    return order[torch.tensor(keep, dtype=torch.int64)], alternatives


def postprocess_with_alternatives(
    box_codes: torch.Tensor,
    class_logits: torch.Tensor,
    anchors: torch.Tensor,
    coder: BoxCoder,
    settings: PostprocessSettings,
) -> list[PostprocessResult]:
    """Per image a :class:`PostprocessResult`.

    ``box_codes`` ``(B, A, 4)``, ``class_logits`` ``(B, A, C)``, ``anchors`` ``(A, 4)`` cxcywh.
    Steps: decode, sigmoid (or calibrated scores), top candidates per class with score
    ``>= score_threshold``, per-class NMS, class-agnostic merging (unless off), per-class
    and overall top-k.
    """
    boxes_all = centres_to_corners(coder.decode(box_codes, anchors)).clamp(0.0, 1.0)
    if settings.calibration is None:
        scores_all = torch.sigmoid(class_logits)
    else:
        scores_all = settings.calibration.scores(class_logits)
    num_classes = class_logits.shape[-1]
    results = []
    for boxes, scores in zip(boxes_all, scores_all, strict=True):
        k = min(_PRE_NMS_PER_CLASS, scores.shape[0])
        top_scores, top_anchor = scores.topk(k, dim=0)  # (k, C)
        labels = torch.arange(num_classes).expand(k, num_classes)
        keep = top_scores >= settings.score_threshold
        cand_scores = top_scores[keep]
        cand_labels = labels[keep]
        cand_boxes = boxes[top_anchor[keep]]
        wide = (cand_boxes[:, 2] > cand_boxes[:, 0]) & (cand_boxes[:, 3] > cand_boxes[:, 1])
        cand_boxes, cand_scores = cand_boxes[wide], cand_scores[wide]
        cand_labels = cand_labels[wide]
        kept = batched_nms(cand_boxes, cand_scores, cand_labels, settings.nms_iou_threshold)
        if settings.merge_iou_threshold is None:
            alternatives: list[list[tuple[int, float]]] = [[] for _ in range(len(kept))]
        else:
            merged, alternatives = merge_across_classes(
                cand_boxes[kept], cand_scores[kept], cand_labels[kept],
                settings.merge_iou_threshold, settings.merge_max_score,
            )  # fmt: skip
            kept = kept[merged]
        kept_labels = cand_labels[kept]
        chosen = torch.arange(len(kept))
        if settings.max_detections_per_class < settings.max_detections:
            rank_in_class = torch.zeros_like(kept)
            for label in kept_labels.unique():
                members = kept_labels == label
                rank_in_class[members] = torch.arange(int(members.sum()))
            chosen = chosen[rank_in_class < settings.max_detections_per_class]
        chosen = chosen[: settings.max_detections]
        kept = kept[chosen]
        results.append(
            PostprocessResult(
                cand_boxes[kept],
                cand_scores[kept],
                cand_labels[kept],
                tuple(tuple(alternatives[i]) for i in chosen.tolist()),
            )
        )
    return results


def postprocess(
    box_codes: torch.Tensor,
    class_logits: torch.Tensor,
    anchors: torch.Tensor,
    coder: BoxCoder,
    settings: PostprocessSettings,
) -> list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
    """Per image ``(boxes (K, 4) normalized xyxy clipped to [0, 1], scores (K,), labels (K,))``,
    sorted by descending score: :func:`postprocess_with_alternatives` without alternatives.
    """
    return [
        (r.boxes, r.scores, r.labels)
        for r in postprocess_with_alternatives(box_codes, class_logits, anchors, coder, settings)
    ]
