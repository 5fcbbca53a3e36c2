"""Results <-> message types that ship with ROS 2, for the node's live topics.

Our own ``msg/`` types cannot be compiled for rclpy here (README, "Interfaces"), so the node
publishes ``visualization_msgs/msg/MarkerArray`` and keeps every field of ``DetectionArray`` /
``MatchedObjectArray`` recoverable. The results are the dataclasses of
:mod:`dragline_perception.results`; each ``*_to_markers`` function has an exact inverse
``*_from_markers`` (floats are written as JSON with their shortest round-trip repr, so a result
survives to the last bit).

``DetectionArray`` of camera ``c`` (``"left"`` / ``"right"``) -> one ``MarkerArray``:

* ``markers[0]``: ``action = DELETEALL``, ``ns = "detections/<c>"``, ``id = 0``; its header is
  the array's header (stamp and frame of the camera image). It clears the previous image's
  boxes in RViz / Foxglove and carries the header even when nothing was detected.
* ``markers[1 + i]`` for detection ``i``: ``LINE_STRIP``, same ns and header, ``id = 1 + i``,
  five points tracing the box in normalized image coordinates ``(x, y, 0)`` (x = column /
  width, y = row / height, as ``Detection.msg``), colour by class, and in ``text`` the
  ``Detection`` as compact JSON, its fields in msg order (``Detection.as_record``):
  ``{"class_id", "label", "score", "xmin", "ymin", "xmax", "ymax"}``. ``text`` is the
  authority; the points are for display.

``MatchedObjectArray`` -> one ``MarkerArray``:

* ``markers[0]``: ``DELETEALL``, ``ns = "matched_objects"``, ``id = 0``, the array's header
  (stamp of the pair, the rig frame).
* per object ``k``: a ``SPHERE``, ns ``matched_objects``, ``id = 1 + k``, at the triangulated
  point in the rig frame (metres; X along the baseline toward the right camera, Y forward,
  Z up; see :mod:`dragline_perception.ranging.camera`), diameter ``max(2 range_sigma_m, 1 m)``;
  ``text`` holds the ``MatchedObject`` as JSON (``left`` / ``right`` nested as above; a NaN
  range field is written as ``null``). An object without a valid range sits at the origin,
  fully transparent.
* per object with a valid range: a ``TEXT_VIEW_FACING`` label ("bucket 123.4 m"), ns
  ``matched_objects/labels``, for viewers; the inverse ignores it.
"""

from __future__ import annotations

import colorsys
import json
import math
from collections.abc import Iterable
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from dragline_perception import results
from dragline_perception.errors import PerceptionError
from dragline_perception.results import Detection, DetectionArray, MatchedObject, MatchedObjectArray

__all__ = [
    "DETECTIONS_NS_PREFIX",
    "MATCHED_LABELS_NS",
    "MATCHED_NS",
    "LiveMessageError",
    "detection_array_from_markers",
    "detection_array_to_markers",
    "header_from_message",
    "header_to_message",
    "matched_array_from_markers",
    "matched_array_to_markers",
    "ns_to_time",
    "object_position",
    "time_to_ns",
]

DETECTIONS_NS_PREFIX = "detections/"
MATCHED_NS = "matched_objects"
MATCHED_LABELS_NS = "matched_objects/labels"
_NS_PER_S = 1_000_000_000
_LINE_WIDTH = 0.004  # normalized image units
_MIN_SPHERE_M = 1.0


class LiveMessageError(PerceptionError, ValueError):
    """A MarkerArray that is not one of the node's encoded result arrays."""


def time_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds."""
    return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)


def ns_to_time(stamp_ns: int) -> Time:
    """Integer nanoseconds -> ``builtin_interfaces/Time`` (``nanosec`` in [0, 1e9))."""
    sec, nanosec = divmod(int(stamp_ns), _NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def header_to_message(header: results.Header) -> Header:
    """:class:`~dragline_perception.results.Header` -> ``std_msgs/Header``."""
    return Header(stamp=ns_to_time(header.stamp_ns), frame_id=str(header.frame_id))


def header_from_message(header: Header) -> results.Header:
    """``std_msgs/Header`` -> :class:`~dragline_perception.results.Header`."""
    return results.Header(time_to_ns(header.stamp), str(header.frame_id))


def _class_colour(class_id: int, alpha: float = 1.0) -> ColorRGBA:
    hue = (class_id * 0.618033988749895) % 1.0
    r, g, b = colorsys.hsv_to_rgb(hue, 0.85, 1.0)
    return ColorRGBA(r=r, g=g, b=b, a=alpha)


def _nan_to_null(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _nan_to_null(item) for key, item in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        if math.isnan(value):
            return None
        raise LiveMessageError(f"cannot encode the infinite value {value!r}")
    return value


def _null_to_nan(value: Any) -> Any:
    if isinstance(value, dict):
        return {key: _null_to_nan(item) for key, item in value.items()}
    return float("nan") if value is None else value


def _encode(result: Detection | MatchedObject) -> str:
    return json.dumps(_nan_to_null(result.as_record()), separators=(",", ":"), allow_nan=False)


def _decode(text: str, what: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise LiveMessageError(f"{what}: marker text is not JSON ({err})") from err
    if not isinstance(value, dict):
        raise LiveMessageError(f"{what}: marker text is not a JSON object")
    return _null_to_nan(value)


def _delete_all(header: Header, ns: str) -> Marker:
    marker = Marker(header=header, ns=ns, id=0, action=Marker.DELETEALL)
    marker.pose.orientation.w = 1.0
    return marker


def _box_strip(detection: Detection, header: Header, ns: str, marker_id: int) -> Marker:
    x0, y0, x1, y1 = detection.xmin, detection.ymin, detection.xmax, detection.ymax
    marker = Marker(header=header, ns=ns, id=marker_id, type=Marker.LINE_STRIP, action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.scale.x = _LINE_WIDTH
    marker.color = _class_colour(int(detection.class_id))
    corners = ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0))
    marker.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in corners]
    marker.text = _encode(detection)
    return marker


def detection_array_to_markers(array: DetectionArray) -> MarkerArray:
    """A :class:`~dragline_perception.results.DetectionArray` -> ``MarkerArray`` (see the
    module docstring)."""
    header = header_to_message(array.header)
    ns = DETECTIONS_NS_PREFIX + str(array.camera)
    markers = [_delete_all(header, ns)]
    markers += [
        _box_strip(detection, header, ns, 1 + i) for i, detection in enumerate(array.detections)
    ]
    return MarkerArray(markers=markers)


def _head(msg: MarkerArray, what: str) -> Marker:
    if not msg.markers or msg.markers[0].action != Marker.DELETEALL:
        raise LiveMessageError(f"{what}: the first marker must be a DELETEALL header marker")
    return msg.markers[0]


def _body(markers: Iterable[Marker], ns: str) -> list[Marker]:
    body = [m for m in markers if m.ns == ns and m.action == Marker.ADD]
    return sorted(body, key=lambda m: m.id)


def detection_array_from_markers(msg: MarkerArray) -> DetectionArray:
    """Inverse of :func:`detection_array_to_markers`."""
    head = _head(msg, "DetectionArray")
    if not head.ns.startswith(DETECTIONS_NS_PREFIX):
        raise LiveMessageError(
            f"DetectionArray: header marker ns {head.ns!r} does not start with "
            f"{DETECTIONS_NS_PREFIX!r}"
        )
    detections = tuple(
        _from_record(Detection, _decode(m.text, "DetectionArray"), "DetectionArray")
        for m in _body(msg.markers[1:], head.ns)
    )
    return DetectionArray(
        header_from_message(head.header), head.ns[len(DETECTIONS_NS_PREFIX) :], detections
    )


def _from_record(cls: Any, record: dict[str, Any], what: str) -> Any:
    """``cls.from_record(record)``, a LiveMessageError when the JSON lacks a field."""
    try:
        return cls.from_record(record)
    except (KeyError, TypeError, ValueError) as err:
        raise LiveMessageError(f"{what}: marker text is not a {cls.__name__} ({err!r})") from err


def object_position(obj: MatchedObject) -> tuple[float, float, float] | None:
    """The triangulated point of a :class:`~dragline_perception.results.MatchedObject` in the
    rig frame, metres.

    ``Y = H`` (perpendicular distance) and ``X = H (cot theta1 - cot theta2) / 2``, which
    follows from the two rays ``X + b/2 = H cot theta1`` and ``b/2 - X = H cot theta2``
    (baseline ``b`` not needed). None when the range is not valid.
    """
    h = obj.perpendicular_distance_m
    theta1, theta2 = obj.left_angle_rad, obj.right_angle_rad
    if not all(math.isfinite(v) for v in (h, theta1, theta2, obj.range_m)):
        return None
    x = 0.5 * h * (math.cos(theta1) / math.sin(theta1) - math.cos(theta2) / math.sin(theta2))
    return (x, h, 0.0)


def _object_markers(obj: MatchedObject, header: Header, marker_id: int) -> list[Marker]:
    position = object_position(obj)
    sphere = Marker(header=header, ns=MATCHED_NS, id=marker_id, type=Marker.SPHERE)
    sphere.pose.orientation.w = 1.0
    sigma = obj.range_sigma_m
    diameter = max(2.0 * sigma, _MIN_SPHERE_M) if math.isfinite(sigma) else _MIN_SPHERE_M
    sphere.scale.x = sphere.scale.y = sphere.scale.z = float(diameter)
    sphere.color = _class_colour(int(obj.class_id), 0.8 if position else 0.0)
    sphere.text = _encode(obj)
    if position is None:
        return [sphere]
    sphere.pose.position = Point(x=position[0], y=position[1], z=position[2])
    label = Marker(header=header, ns=MATCHED_LABELS_NS, id=marker_id, type=Marker.TEXT_VIEW_FACING)
    label.pose.orientation.w = 1.0
    label.pose.position = Point(x=position[0], y=position[1], z=position[2] + diameter)
    label.scale.z = max(1.0, 0.03 * obj.range_m)
    label.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    label.text = f"{obj.label} {obj.range_m:.1f} m"
    return [sphere, label]


def matched_array_to_markers(array: MatchedObjectArray) -> MarkerArray:
    """A :class:`~dragline_perception.results.MatchedObjectArray` -> ``MarkerArray`` (see the
    module docstring)."""
    header = header_to_message(array.header)
    markers = [_delete_all(header, MATCHED_NS)]
    for k, obj in enumerate(array.objects):
        markers += _object_markers(obj, header, 1 + k)
    return MarkerArray(markers=markers)


def matched_array_from_markers(msg: MarkerArray) -> MatchedObjectArray:
    """Inverse of :func:`matched_array_to_markers` (label markers are skipped)."""
    head = _head(msg, "MatchedObjectArray")
    if head.ns != MATCHED_NS:
        raise LiveMessageError(
            f"MatchedObjectArray: header marker ns {head.ns!r}, expected {MATCHED_NS!r}"
        )
    objects = tuple(
        _from_record(MatchedObject, _decode(m.text, "MatchedObjectArray"), "MatchedObjectArray")
        for m in _body(msg.markers[1:], MATCHED_NS)
    )
    return MatchedObjectArray(header_from_message(head.header), objects)
