"""results.py: the dataclasses are the msg/ definitions (names, order, types), frozen and exact.

The reference is the ``.msg`` text itself, read by rosidl's own parser, so a field added to,
renamed in or moved within a definition fails here until the dataclass follows.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from rosidl_adapter.parser import parse_message_file

from dragline_perception import interfaces, results
from dragline_perception.data.annotations import ImageDetections
from dragline_perception.pipeline import RangedObject, StereoResult
from dragline_perception.ranging.triangulation import try_triangulate
from dragline_perception.results import (
    Detection,
    DetectionArray,
    Header,
    MatchedObject,
    MatchedObjectArray,
)

MSG_DIR = Path(__file__).resolve().parents[2] / "msg"
NAMES = ("unknown", "bucket", "truck")

#: msg/ primitive types -> the Python type of the dataclass field.
PRIMITIVES = {"uint16": int, "string": str, "float32": float, "float64": float}


def _expected_type(msg_type) -> object:
    """The dataclass field type a rosidl field type maps to."""
    if msg_type.is_primitive_type():
        base = PRIMITIVES[msg_type.type]
    elif (msg_type.pkg_name, msg_type.type) == ("std_msgs", "Header"):
        base = Header
    else:
        assert msg_type.pkg_name == interfaces.PACKAGE
        base = getattr(results, msg_type.type)
    if msg_type.is_array:
        assert msg_type.is_dynamic_array() and not msg_type.is_upper_bound
        return tuple[base, ...]
    return base


@pytest.mark.parametrize("name", interfaces.MESSAGE_NAMES)
def test_dataclass_fields_are_the_msg_fields_in_order(name: str) -> None:
    spec = parse_message_file(interfaces.PACKAGE, str(MSG_DIR / f"{name}.msg"))
    cls = getattr(results, name)
    assert dataclasses.is_dataclass(cls) and name in results.__all__
    assert [f.name for f in dataclasses.fields(cls)] == [f.name for f in spec.fields]
    hints = typing.get_type_hints(cls)
    assert [hints[f.name] for f in spec.fields] == [_expected_type(f.type) for f in spec.fields]


def test_every_msg_definition_has_its_dataclass() -> None:
    stems = sorted(p.stem for p in MSG_DIR.glob("*.msg"))
    assert stems == sorted(interfaces.MESSAGE_NAMES)
    assert sorted(results.__all__) == sorted([*stems, "Header"])
    assert [f.name for f in dataclasses.fields(Header)] == ["stamp_ns", "frame_id"]


def _result() -> StereoResult:
    boxes = np.array([[16.0, 12.0, 80.0, 60.0], [-5.0, 0.0, 200.0, 130.0]])
    left = ImageDetections(boxes, np.array([0.875, 0.5], np.float32), np.array([1, 2]))
    right = ImageDetections(boxes - [8.0, 0.0, 8.0, 0.0], left.scores, left.labels)
    valid = try_triangulate(1.3, 1.2, 10.0, theta1_sigma_rad=1e-3, theta2_sigma_rad=1e-3)
    parallel = try_triangulate(math.pi / 2, math.pi / 2, 10.0)  # rays never meet
    objects = [RangedObject(1, 0, 0, 0.75, valid), RangedObject(2, 1, 1, 0.5, parallel)]
    return StereoResult(42, left, right, (160, 120), (160, 120), objects, Counter())


def test_builders_normalize_clip_and_keep_unranged_matches() -> None:
    result = _result()
    array = DetectionArray.from_detections(
        result.left, result.left_size, "left", 7, "left_camera", NAMES
    )
    assert array.header == Header(7, "left_camera") and array.camera == "left"
    assert array.detections[0] == Detection(1, "bucket", 0.875, 0.1, 0.1, 0.5, 0.5)
    clipped = array.detections[1]  # the box runs off the image on three sides
    assert (clipped.xmin, clipped.ymin, clipped.xmax, clipped.ymax) == (0.0, 0.0, 1.0, 1.0)
    matched = MatchedObjectArray.from_result(result, "stereo_rig", NAMES)
    assert matched.header == Header(42, "stereo_rig")
    first, second = matched.objects
    assert first.left == array.detections[0] and first.label == "bucket"
    assert first.range_m == pytest.approx(result.objects[0].range.range_m)
    assert math.isnan(second.range_m) and math.isnan(second.perpendicular_distance_m)
    assert MatchedObjectArray.from_result(result, "rig", NAMES, stamp_ns=9).header.stamp_ns == 9


def test_results_are_frozen_hashable_and_round_trip_through_records() -> None:
    result = _result()
    matched = MatchedObjectArray.from_result(result, "stereo_rig", NAMES)
    with pytest.raises(dataclasses.FrozenInstanceError):
        matched.objects[0].range_m = 1.0  # type: ignore[misc]
    assert isinstance(matched.objects, tuple)
    first = matched.objects[0]  # hashable: usable as a key, equal copies hash alike
    assert {first: "ranged"}[MatchedObject.from_record(first.as_record())] == "ranged"
    record = matched.as_record()
    assert list(record) == ["header", "objects"]
    assert list(record["objects"][0]) == [f.name for f in dataclasses.fields(MatchedObject)]
    assert record["objects"][0]["left"] == dataclasses.asdict(matched.objects[0].left)
    assert MatchedObject.from_record(record["objects"][0]) == matched.objects[0]
    assert Header.from_record(record["header"]) == matched.header
