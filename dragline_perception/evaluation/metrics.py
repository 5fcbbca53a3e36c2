"""DragNet detection metrics in numpy (no torch): one import for the three protocols.

Inputs are per-image pairs, ``ground_truth[i]`` (:class:`ImageAnnotation`) with
``detections[i]`` (:class:`ImageDetections`): pixel xyxy boxes, 0-based labels into
:data:`~dragline_perception.detection.classes.CLASS_NAMES`. Results are frozen dataclasses
of counts; rates are derived from them, ``nan`` where their denominator is 0, and
``as_dict()`` gives plain Python numbers (``None`` for ``nan``) for JSON model cards.

- :func:`voc_map` (:mod:`.voc`): PASCAL VOC average precision per class and mAP.
- :func:`confusion_matrix` (:mod:`.confusion`): thesis Figure 4.16 with an "Undetected"
  column, per-class accuracy (mean 82.6% in the thesis), detection rate (25 of 288
  undetected: 91.3%), per-class precision and recall.
- :func:`detection_rate_by_phase` (:mod:`.video`): the bucket-pose video protocol of 4.6.2.
"""

from __future__ import annotations

from dragline_perception.evaluation.confusion import (
    SIZE_BINS,
    UNDETECTED,
    ConfusionResult,
    confusion_matrix,
    detection_rate_by_size,
    match_detections,
)
from dragline_perception.evaluation.errors import EvaluationError
from dragline_perception.evaluation.video import (
    PHASES,
    PhaseDetectionResult,
    PhaseStats,
    VideoFrame,
    detection_rate_by_phase,
    sample_frames,
)
from dragline_perception.evaluation.voc import (
    MapResult,
    average_precision,
    ranked_precision_recall,
    voc_map,
)

__all__ = [
    "PHASES",
    "UNDETECTED",
    "ConfusionResult",
    "EvaluationError",
    "MapResult",
    "PhaseDetectionResult",
    "PhaseStats",
    "VideoFrame",
    "average_precision",
    "confusion_matrix",
    "detection_rate_by_phase",
    "detection_rate_by_size",
    "SIZE_BINS",
    "match_detections",
    "ranked_precision_recall",
    "sample_frames",
    "voc_map",
]
