"""A pipeline result as frozen dataclasses whose fields are exactly those of the msg/ definitions.

:class:`Detection`, :class:`DetectionArray`, :class:`MatchedObject` and
:class:`MatchedObjectArray` have the fields of ``msg/<Name>.msg``, in the same order (a test
parses the definitions and compares); a ``std_msgs/Header`` is a :class:`Header` of
``stamp_ns`` and ``frame_id``. Sequences are tuples, so every result is immutable and hashable.
They are the one form both shells start from: bag replay turns them into the msg/ types of a
rosbags typestore (:mod:`dragline_perception.bags.convert`); the live node turns them into
message types that ship with ROS 2 and back (:mod:`dragline_perception.node.live_messages`).
Comparing results is how a test checks that replay and the node say the same thing.

Stamps are integer nanoseconds (``stamp_ns``), split into ``sec``/``nanosec`` only when a
message is built. :meth:`as_record` gives the plain nested dict of builtins (for JSON).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dragline_perception.core.detections import ImageDetections
from dragline_perception.pipeline import StereoResult

__all__ = ["Detection", "DetectionArray", "Header", "MatchedObject", "MatchedObjectArray"]


class _Record:
    """``as_record``: the plain-dict form (``dataclasses.asdict``; tuples stay tuples)."""

    def as_record(self) -> dict[str, Any]:
        """The fields as a nested dict of builtins, in msg/ field order."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]


@dataclass(frozen=True)
class Header(_Record):
    """``std_msgs/Header``: ``stamp_ns`` integer nanoseconds, ``frame_id``."""

    stamp_ns: int
    frame_id: str

    @classmethod
    def from_record(cls, record: Mapping[str, Any]) -> Header:
        """Inverse of :meth:`as_record`."""
        return cls(int(record["stamp_ns"]), str(record["frame_id"]))


@dataclass(frozen=True)
class Detection(_Record):
    """``Detection.msg``: class, score (in [0, 1]) and the box in normalized image
    coordinates (x = column / width, y = row / height, each in [0, 1])."""

    class_id: int
    label: str
    score: float
    xmin: float
    ymin: float
    xmax: float
    ymax: float

    @classmethod
    def from_detections(
        cls,
        detections: ImageDetections,
        index: int,
        size: tuple[int, int],
        class_names: Sequence[str],
    ) -> Detection:
        """Detection ``index`` of ``detections``, its box normalized by the image ``size``
        (w, h) and clipped to [0, 1]."""
        width, height = size
        xmin, ymin, xmax, ymax = detections.boxes[index] / np.array([width, height, width, height])
        class_id = int(detections.labels[index])
        return cls(
            class_id,
            class_names[class_id],
            float(detections.scores[index]),
            _clip(xmin),
            _clip(ymin),
            _clip(xmax),
            _clip(ymax),
        )

    @classmethod
    def from_record(cls, record: Mapping[str, Any]) -> Detection:
        """Inverse of :meth:`as_record`."""
        return cls(
            int(record["class_id"]),
            str(record["label"]),
            *(float(record[name]) for name in ("score", "xmin", "ymin", "xmax", "ymax")),
        )


@dataclass(frozen=True)
class DetectionArray(_Record):
    """``DetectionArray.msg``: all detections in one image of camera ``"left"`` or ``"right"``
    (``header``: the image's stamp and that camera's frame)."""

    header: Header
    camera: str
    detections: tuple[Detection, ...]

    @classmethod
    def from_detections(
        cls,
        detections: ImageDetections,
        size: tuple[int, int],
        camera: str,
        stamp_ns: int,
        frame_id: str,
        class_names: Sequence[str],
    ) -> DetectionArray:
        """The array of one camera's image of ``size`` (w, h)."""
        return cls(
            Header(int(stamp_ns), frame_id),
            camera,
            tuple(
                Detection.from_detections(detections, i, size, class_names)
                for i in range(len(detections))
            ),
        )


@dataclass(frozen=True)
class MatchedObject(_Record):
    """``MatchedObject.msg``: one object matched between the views and ranged; angles in
    radians, distances in metres (NaN when the rays could not be triangulated)."""

    class_id: int
    label: str
    left: Detection
    right: Detection
    iou: float
    left_angle_rad: float
    right_angle_rad: float
    range_m: float
    range_sigma_m: float
    perpendicular_distance_m: float

    @classmethod
    def from_record(cls, record: Mapping[str, Any]) -> MatchedObject:
        """Inverse of :meth:`as_record`."""
        floats = ("iou", "left_angle_rad", "right_angle_rad", "range_m", "range_sigma_m",
                  "perpendicular_distance_m")
        values = {name: float(record[name]) for name in floats}
        return cls(
            class_id=int(record["class_id"]),
            label=str(record["label"]),
            left=Detection.from_record(record["left"]),
            right=Detection.from_record(record["right"]),
            **values,
        )


@dataclass(frozen=True)
class MatchedObjectArray(_Record):
    """``MatchedObjectArray.msg``: all objects matched in one pair (``header``: the pair's
    stamp, the stereo rig's frame)."""

    header: Header
    objects: tuple[MatchedObject, ...]

    @classmethod
    def from_result(
        cls,
        result: StereoResult,
        frame_id: str,
        class_names: Sequence[str],
        stamp_ns: int | None = None,
    ) -> MatchedObjectArray:
        """The array of one pair, stamped ``stamp_ns`` (default the result's). Objects whose
        rays could not be triangulated are kept with NaN range fields (the match itself is
        still a fact)."""
        objects = []
        for obj in result.objects:
            ranged = obj.range
            objects.append(
                MatchedObject(
                    class_id=int(obj.class_id),
                    label=class_names[obj.class_id],
                    left=Detection.from_detections(
                        result.left, obj.left_index, result.left_size, class_names
                    ),
                    right=Detection.from_detections(
                        result.right, obj.right_index, result.right_size, class_names
                    ),
                    iou=float(obj.iou),
                    left_angle_rad=float(ranged.theta1_rad),
                    right_angle_rad=float(ranged.theta2_rad),
                    range_m=_finite(ranged.range_m),
                    range_sigma_m=_finite(ranged.range_sigma_m),
                    perpendicular_distance_m=_finite(ranged.perpendicular_distance_m),
                )
            )
        stamp = result.stamp_ns if stamp_ns is None else stamp_ns
        return cls(Header(int(stamp), frame_id), tuple(objects))


def _clip(value: float) -> float:
    return float(min(max(value, 0.0), 1.0))


def _finite(value: float) -> float:
    return float(value) if math.isfinite(value) else float("nan")
