"""Results <-> live MarkerArrays: exact round trips of the dataclasses from results.py."""

from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter

import numpy as np
import pytest
from visualization_msgs.msg import Marker, MarkerArray

from dragline_perception.data.annotations import ImageDetections
from dragline_perception.detection.classes import CLASS_NAMES
from dragline_perception.node.live_messages import (
    MATCHED_LABELS_NS,
    LiveMessageError,
    detection_array_from_markers,
    detection_array_to_markers,
    matched_array_from_markers,
    matched_array_to_markers,
    ns_to_time,
    object_position,
    time_to_ns,
)
from dragline_perception.pipeline import RangedObject, StereoResult
from dragline_perception.ranging.triangulation import try_triangulate
from dragline_perception.results import DetectionArray, MatchedObjectArray

STAMP_NS = 1_700_000_123_456_789_012
SIZE = (640, 480)


def _detections() -> ImageDetections:
    boxes = np.array(
        [[10.5, 20.25, 200.0, 300.125], [0.0, 0.0, 640.0, 480.0], [300, 100, 330, 160]]
    )
    scores = np.array([0.9123456, 0.5, 0.333333343], dtype=np.float32)
    return ImageDetections(boxes, scores, np.array([3, 0, 17]))


def _result(theta1: float = 1.3, theta2: float = 1.2) -> StereoResult:
    left = _detections()
    right = ImageDetections(left.boxes - [4.0, 0.0, 4.0, 0.0], left.scores, left.labels)
    valid = try_triangulate(theta1, theta2, 10.0, theta1_sigma_rad=1e-3, theta2_sigma_rad=1e-3)
    parallel = try_triangulate(math.pi / 2, math.pi / 2, 10.0)  # rays never meet: NaN range
    assert valid.valid and not parallel.valid
    objects = [RangedObject(3, 0, 0, 0.97, valid), RangedObject(17, 2, 2, 0.81, parallel)]
    return StereoResult(STAMP_NS, left, right, SIZE, SIZE, objects, Counter())


def _left_array() -> DetectionArray:
    return DetectionArray.from_detections(_detections(), SIZE, "left", STAMP_NS, "cam", CLASS_NAMES)


def _same(a, b) -> bool:
    """Equality with NaN == NaN, through nested dataclasses, dicts and tuples."""
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and _same(a.as_record(), b.as_record())
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return type(a) is type(b) and a == b


def test_stamp_conversion_is_exact_both_ways():
    stamp = ns_to_time(STAMP_NS)
    assert (stamp.sec, stamp.nanosec) == (1_700_000_123, 456_789_012)
    assert time_to_ns(stamp) == STAMP_NS
    assert time_to_ns(ns_to_time(0)) == 0


@pytest.mark.parametrize("camera", ["left", "right"])
def test_detection_array_round_trip_is_exact(camera):
    record = DetectionArray.from_detections(
        _detections(), SIZE, camera, STAMP_NS, "cam_optical", CLASS_NAMES
    )
    msg = detection_array_to_markers(record)
    assert isinstance(msg, MarkerArray)
    head, *boxes = msg.markers
    assert head.action == Marker.DELETEALL and head.ns == f"detections/{camera}"
    assert time_to_ns(head.header.stamp) == STAMP_NS and head.header.frame_id == "cam_optical"
    assert [m.id for m in boxes] == [1, 2, 3]
    assert all(m.type == Marker.LINE_STRIP and m.header == head.header for m in boxes)
    back = detection_array_from_markers(msg)
    assert _same(back, record)
    assert back == record  # no NaN in detections: plain equality holds too


def test_detection_markers_trace_the_normalized_box():
    record = _left_array()
    first = detection_array_to_markers(record).markers[1]
    d = record.detections[0]
    xs = [p.x for p in first.points]
    ys = [p.y for p in first.points]
    assert xs == [d.xmin, d.xmax, d.xmax, d.xmin, d.xmin]
    assert ys == [d.ymin, d.ymin, d.ymax, d.ymax, d.ymin]
    assert d.xmin == pytest.approx(10.5 / 640) and d.label == CLASS_NAMES[3]


def test_marker_text_is_the_detection_as_compact_json_in_msg_field_order():
    record = _left_array()
    d = record.detections[0]
    names = ("class_id", "label", "score", "xmin", "ymin", "xmax", "ymax")
    expected = json.dumps({n: getattr(d, n) for n in names}, separators=(",", ":"))
    assert detection_array_to_markers(record).markers[1].text == expected


def test_empty_detection_array_keeps_its_header():
    empty = ImageDetections(np.zeros((0, 4)), np.zeros(0, np.float32), np.zeros(0, np.int64))
    record = DetectionArray.from_detections(
        empty, SIZE, "right", STAMP_NS, "right_cam", CLASS_NAMES
    )
    msg = detection_array_to_markers(record)
    assert len(msg.markers) == 1
    assert detection_array_from_markers(msg) == record


def test_matched_array_round_trip_is_exact_with_nan_ranges():
    record = MatchedObjectArray.from_result(_result(), "stereo_rig", CLASS_NAMES)
    assert math.isnan(record.objects[1].range_m)
    msg = matched_array_to_markers(record)
    back = matched_array_from_markers(msg)
    assert _same(back, record)
    assert back.objects[0] == record.objects[0]  # exact floats, nested left/right


def test_matched_markers_put_a_sphere_at_the_triangulated_point():
    record = MatchedObjectArray.from_result(_result(), "stereo_rig", CLASS_NAMES)
    msg = matched_array_to_markers(record)
    spheres = [m for m in msg.markers if m.type == Marker.SPHERE]
    labels = [m for m in msg.markers if m.ns == MATCHED_LABELS_NS]
    assert len(spheres) == 2 and len(labels) == 1  # the unranged object gets no label
    obj = record.objects[0]
    # Independent reference: intersect the two rays from (-b/2, 0) and (+b/2, 0).
    b, t1, t2 = 10.0, obj.left_angle_rad, obj.right_angle_rad
    a = np.array([[math.cos(t1), math.cos(t2)], [math.sin(t1), -math.sin(t2)]])
    s1, _ = np.linalg.solve(a, [b, 0.0])
    point = (-b / 2 + s1 * math.cos(t1), s1 * math.sin(t1))
    p = spheres[0].pose.position
    assert (p.x, p.y, p.z) == pytest.approx((*point, 0.0), rel=1e-9, abs=1e-9)
    assert math.hypot(p.x, p.y) == pytest.approx(obj.range_m, rel=1e-9)
    assert object_position(record.objects[1]) is None
    assert spheres[1].color.a == 0.0
    assert labels[0].text.startswith(f"{obj.label} ") and labels[0].text.endswith(" m")


def test_empty_matched_array_round_trip():
    result = _result()
    result.objects = []
    record = MatchedObjectArray.from_result(result, "rig", CLASS_NAMES)
    assert matched_array_from_markers(matched_array_to_markers(record)) == record


def test_foreign_marker_arrays_are_refused():
    with pytest.raises(LiveMessageError, match="first marker must be a DELETEALL"):
        detection_array_from_markers(MarkerArray())
    record = _left_array()
    with pytest.raises(LiveMessageError, match="expected 'matched_objects'"):
        matched_array_from_markers(detection_array_to_markers(record))
    msg = detection_array_to_markers(record)
    msg.markers[1].text = "not json"
    with pytest.raises(LiveMessageError, match="not JSON"):
        detection_array_from_markers(msg)
    msg.markers[1].text = '{"class_id":3}'  # JSON, but not a whole Detection
    with pytest.raises(LiveMessageError, match="not a Detection"):
        detection_array_from_markers(msg)
