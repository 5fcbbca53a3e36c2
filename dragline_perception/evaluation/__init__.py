"""Detector evaluation: VOC mAP, confusion matrix with an Undetected column, video protocol.

numpy only (no torch); matplotlib is imported only when a plot is drawn. Layers, each
importing only those before it: ``errors`` -> ``box_ops`` (IoU, IoA) -> ``voc`` (AP, mAP) /
``confusion`` (thesis Figure 4.16) -> ``video`` (thesis 4.6.2 per-phase detection rate)
-> ``metrics`` (one import for all three) -> ``report`` (PNG figures, JSON).
"""

from dragline_perception.evaluation.box_ops import (
    box_area,
    pairwise_intersection,
    pairwise_ioa,
    pairwise_iou,
)
from dragline_perception.evaluation.metrics import (
    PHASES,
    UNDETECTED,
    ConfusionResult,
    EvaluationError,
    MapResult,
    PhaseDetectionResult,
    PhaseStats,
    VideoFrame,
    average_precision,
    confusion_matrix,
    detection_rate_by_phase,
    detection_rate_by_size,
    match_detections,
    ranked_precision_recall,
    sample_frames,
    voc_map,
)
from dragline_perception.evaluation.report import (
    plot_class_metrics,
    plot_confusion_matrix,
    to_json,
    write_json,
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
    "box_area",
    "confusion_matrix",
    "detection_rate_by_phase",
    "detection_rate_by_size",
    "match_detections",
    "pairwise_intersection",
    "pairwise_ioa",
    "pairwise_iou",
    "plot_class_metrics",
    "plot_confusion_matrix",
    "ranked_precision_recall",
    "sample_frames",
    "to_json",
    "voc_map",
    "write_json",
]
