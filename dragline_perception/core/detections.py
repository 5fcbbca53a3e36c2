"""What a detector found in one image: the record the detector, pipeline and evaluation share.

Boxes are in pixels, ``(xmin, ymin, xmax, ymax)``, origin at the top-left corner of the
image, x to the right, y down; a box covers the continuous pixel-area ``[xmin, xmax) x
[ymin, ymax)``. Labels are 0-based class ids into the detector's label map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dragline_perception.errors import PerceptionError

__all__ = ["AnnotationError", "ImageDetections"]


class AnnotationError(PerceptionError, ValueError):
    """A box or label that cannot be right (outside the image, inverted, unknown class)."""


@dataclass(frozen=True)
class ImageDetections:
    """One image's detections.

    Attributes:
        boxes: ``(M, 4)`` float64, pixel ``xmin, ymin, xmax, ymax``.
        scores: ``(M,)`` float64 confidences in [0, 1], any order.
        labels: ``(M,)`` int64 class ids.
    """

    boxes: np.ndarray
    scores: np.ndarray
    labels: np.ndarray

    def __post_init__(self) -> None:
        boxes = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 4)
        scores = np.asarray(self.scores, dtype=np.float64).reshape(-1)
        labels = np.asarray(self.labels, dtype=np.int64).reshape(-1)
        if not (len(boxes) == len(scores) == len(labels)):
            raise AnnotationError(
                f"{len(boxes)} boxes, {len(scores)} scores and {len(labels)} labels"
            )
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "scores", scores)
        object.__setattr__(self, "labels", labels)

    def __len__(self) -> int:
        return len(self.labels)

    def above(self, score_threshold: float) -> ImageDetections:
        """The detections whose score is at least ``score_threshold`` (offline scoring at
        several operating points; the pipeline's threshold is applied in post-processing)."""
        keep = self.scores >= score_threshold
        return ImageDetections(self.boxes[keep], self.scores[keep], self.labels[keep])

    @classmethod
    def empty(cls) -> ImageDetections:
        return cls(np.zeros((0, 4)), np.zeros(0), np.zeros(0, dtype=np.int64))
