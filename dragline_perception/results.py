"""A pipeline result as plain records with exactly the fields of the msg/ definitions.

``DetectionArray`` / ``MatchedObjectArray`` content as nested dicts of builtins: the one form
both shells start from. Bag replay turns these records into the msg/ types of a rosbags
typestore; the live node turns them into message types that ship with ROS 2 and back
(:mod:`dragline_perception.node.live_messages`). Comparing records is how a test checks that
replay and the node say the same thing.

Stamps are integer nanoseconds (``stamp_ns``), split into ``sec``/``nanosec`` only when a
message is built.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from dragline_perception.core.detections import ImageDetections
from dragline_perception.pipeline import StereoResult

__all__ = ["detection_array_record", "detection_record", "matched_array_record"]

Record = dict[str, Any]


def detection_record(
    detections: ImageDetections, index: int, size: tuple[int, int], class_names: Sequence[str]
) -> Record:
    """One ``Detection``: class, score and the box normalized by the image ``size`` (w, h)."""
    width, height = size
    xmin, ymin, xmax, ymax = detections.boxes[index] / np.array([width, height, width, height])
    class_id = int(detections.labels[index])
    clip = lambda v: float(min(max(v, 0.0), 1.0))  # noqa: E731
    return {
        "class_id": class_id,
        "label": class_names[class_id],
        "score": float(detections.scores[index]),
        "xmin": clip(xmin),
        "ymin": clip(ymin),
        "xmax": clip(xmax),
        "ymax": clip(ymax),
    }


def detection_array_record(
    detections: ImageDetections,
    size: tuple[int, int],
    camera: str,
    stamp_ns: int,
    frame_id: str,
    class_names: Sequence[str],
) -> Record:
    """``DetectionArray`` of one camera's image."""
    return {
        "header": {"stamp_ns": int(stamp_ns), "frame_id": frame_id},
        "camera": camera,
        "detections": [
            detection_record(detections, i, size, class_names) for i in range(len(detections))
        ],
    }


def _finite(value: float) -> float:
    return float(value) if math.isfinite(value) else float("nan")


def matched_array_record(
    result: StereoResult, frame_id: str, class_names: Sequence[str], stamp_ns: int | None = None
) -> Record:
    """``MatchedObjectArray`` of one pair. Objects whose rays could not be triangulated are
    kept with NaN range fields (the match itself is still a fact)."""
    objects = []
    for obj in result.objects:
        left = detection_record(result.left, obj.left_index, result.left_size, class_names)
        right = detection_record(result.right, obj.right_index, result.right_size, class_names)
        ranged = obj.range
        objects.append(
            {
                "class_id": obj.class_id,
                "label": class_names[obj.class_id],
                "left": left,
                "right": right,
                "iou": float(obj.iou),
                "left_angle_rad": float(ranged.theta1_rad),
                "right_angle_rad": float(ranged.theta2_rad),
                "range_m": _finite(ranged.range_m),
                "range_sigma_m": _finite(ranged.range_sigma_m),
                "perpendicular_distance_m": _finite(ranged.perpendicular_distance_m),
            }
        )
    return {
        "header": {
            "stamp_ns": int(result.stamp_ns if stamp_ns is None else stamp_ns),
            "frame_id": frame_id,
        },
        "objects": objects,
    }
