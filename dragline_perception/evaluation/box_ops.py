"""Pairwise box overlaps for evaluation: the shared numpy box operations of
:mod:`dragline_perception.core.boxes` (intersection, IoU, IoA; no torch), re-exported here so
that evaluation code reads as before. A bad box array raises
:class:`~dragline_perception.core.boxes.BoxError`.
"""

from __future__ import annotations

from dragline_perception.core.boxes import (
    BoxError,
    box_area,
    pairwise_intersection,
    pairwise_ioa,
    pairwise_iou,
)

__all__ = ["BoxError", "box_area", "pairwise_intersection", "pairwise_ioa", "pairwise_iou"]
