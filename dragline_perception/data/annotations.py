"""One image's labelled boxes: the plain record every reader, writer and generator shares.

Boxes are in pixels, ``(xmin, ymin, xmax, ymax)``, origin at the top-left corner of the
image, x to the right, y down; a box covers the continuous pixel-area ``[xmin, xmax) x
[ymin, ymax)`` (so a box of one pixel at column 3 is ``xmin=3, xmax=4``). Labels are 0-based
class ids into :data:`dragline_perception.detection.classes.CLASS_NAMES`.

:class:`ImageDetections` (what a detector found) lives in :mod:`dragline_perception.core`, which
onboard code imports; it is re-exported here for the offline readers and writers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dragline_perception.core.detections import AnnotationError, ImageDetections
from dragline_perception.detection.classes import CLASS_NAMES

__all__ = ["AnnotationError", "ImageAnnotation", "ImageDetections"]


@dataclass(frozen=True)
class ImageAnnotation:
    """The labelled objects of one image.

    Attributes:
        filename: image file name (relative to its dataset folder), or a scene id.
        width, height: image size in pixels.
        boxes: ``(N, 4)`` float64, pixel ``xmin, ymin, xmax, ymax``.
        labels: ``(N,)`` int64 class ids.
        difficult: ``(N,)`` bool, VOC's "difficult" flag (excluded from mAP as in VOC).
    """

    filename: str
    width: int
    height: int
    boxes: np.ndarray
    labels: np.ndarray
    difficult: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        boxes = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 4)
        labels = np.asarray(self.labels, dtype=np.int64).reshape(-1)
        difficult = (
            np.zeros(len(labels), dtype=bool)
            if self.difficult is None
            else np.asarray(self.difficult, dtype=bool).reshape(-1)
        )
        object.__setattr__(self, "boxes", boxes)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "difficult", difficult)
        self.validate()

    def __len__(self) -> int:
        return len(self.labels)

    def validate(self) -> None:
        """Raise :class:`AnnotationError` naming the first bad box or label."""
        if self.width <= 0 or self.height <= 0:
            raise AnnotationError(f"{self.filename}: image size {self.width}x{self.height}")
        if not (len(self.boxes) == len(self.labels) == len(self.difficult)):
            raise AnnotationError(
                f"{self.filename}: {len(self.boxes)} boxes, {len(self.labels)} labels, "
                f"{len(self.difficult)} difficult flags"
            )
        for index, (box, label) in enumerate(zip(self.boxes, self.labels, strict=True)):
            xmin, ymin, xmax, ymax = box
            if not np.all(np.isfinite(box)):
                raise AnnotationError(f"{self.filename}: box {index} is not finite: {box}")
            if not (xmin < xmax and ymin < ymax):
                raise AnnotationError(f"{self.filename}: box {index} is empty or inverted: {box}")
            tol = 1e-6
            if xmin < -tol or ymin < -tol or xmax > self.width + tol or ymax > self.height + tol:
                raise AnnotationError(
                    f"{self.filename}: box {index} {box} lies outside the "
                    f"{self.width}x{self.height} image"
                )
            if not 0 <= label < len(CLASS_NAMES):
                raise AnnotationError(
                    f"{self.filename}: box {index} has label {label}, "
                    f"not in 0..{len(CLASS_NAMES) - 1}"
                )

    def normalized_boxes(self) -> np.ndarray:
        """``(N, 4)`` boxes divided by width and height: the detector's coordinates."""
        scale = np.array([self.width, self.height, self.width, self.height], dtype=np.float64)
        return self.boxes / scale
