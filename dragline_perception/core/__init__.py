"""Records and box operations shared by onboard and offline code.

The lowest layer of ``dragline_perception`` besides :mod:`dragline_perception.errors`: it
imports nothing else of the package, so the onboard modules (detection, ranging, pipeline,
node) and the offline ones (data, training, evaluation, bags) can all build on it without
importing each other (``test/test_package_layers.py`` checks this).
"""

from dragline_perception.core.boxes import (
    BoxError,
    box_area,
    group_overlapping,
    pairwise_intersection,
    pairwise_ioa,
    pairwise_iou,
)
from dragline_perception.core.detections import AnnotationError, ImageDetections

__all__ = [
    "AnnotationError",
    "BoxError",
    "ImageDetections",
    "box_area",
    "group_overlapping",
    "pairwise_intersection",
    "pairwise_ioa",
    "pairwise_iou",
]
