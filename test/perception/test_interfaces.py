"""msg/*.msg: rosidl's own parser accepts them and rosbags round-trips them through CDR."""

from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_typestore
from rosidl_adapter.parser import parse_message_file, parse_message_string

from dragline_perception import interfaces

MSG_DIR = Path(__file__).resolve().parents[2] / "msg"

BOX = [("xmin", "float32"), ("ymin", "float32"), ("xmax", "float32"), ("ymax", "float32")]
EXPECTED_FIELDS = {
    "Detection": [("class_id", "uint16"), ("label", "string"), ("score", "float32"), *BOX],
    "DetectionArray": [
        ("header", "std_msgs/Header"),
        ("camera", "string"),
        ("detections", "dragline_perception/Detection[]"),
    ],
    "MatchedObject": [
        ("class_id", "uint16"),
        ("label", "string"),
        ("left", "dragline_perception/Detection"),
        ("right", "dragline_perception/Detection"),
        ("iou", "float32"),
        ("left_angle_rad", "float64"),
        ("right_angle_rad", "float64"),
        ("range_m", "float64"),
        ("range_sigma_m", "float64"),
        ("perpendicular_distance_m", "float64"),
    ],
    "MatchedObjectArray": [
        ("header", "std_msgs/Header"),
        ("objects", "dragline_perception/MatchedObject[]"),
    ],
}


def test_every_definition_is_known():
    assert sorted(p.stem for p in MSG_DIR.glob("*.msg")) == sorted(interfaces.MESSAGE_NAMES)
    assert sorted(EXPECTED_FIELDS) == sorted(interfaces.MESSAGE_NAMES)


@pytest.mark.parametrize("name", interfaces.MESSAGE_NAMES)
def test_rosidl_parser_reads_fields(name):
    spec = parse_message_file(interfaces.PACKAGE, str(MSG_DIR / f"{name}.msg"))
    assert str(spec.base_type) == f"{interfaces.PACKAGE}/{name}"
    assert [(f.name, str(f.type)) for f in spec.fields] == EXPECTED_FIELDS[name]
    assert spec.constants == []


@pytest.mark.parametrize("name", interfaces.MESSAGE_NAMES)
def test_every_field_documents_itself(name):
    spec = parse_message_string(interfaces.PACKAGE, name, (MSG_DIR / f"{name}.msg").read_text())
    for field in spec.fields:
        assert field.annotations.get("comment"), f"{name}.{field.name} has no comment"


def test_load_definitions_reads_the_source_tree():
    definitions = interfaces.load_definitions(MSG_DIR)
    assert list(definitions) == [f"dragline_perception/msg/{n}" for n in interfaces.MESSAGE_NAMES]
    assert (
        definitions["dragline_perception/msg/Detection"] == (MSG_DIR / "Detection.msg").read_text()
    )


def test_load_definitions_names_a_missing_file(tmp_path):
    with pytest.raises(interfaces.InterfaceError, match="Detection.msg"):
        interfaces.load_definitions(tmp_path)


def test_register_adds_types_to_a_jazzy_typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    assert interfaces.register(store) is store
    for name in interfaces.MESSAGE_NAMES:
        assert f"dragline_perception/msg/{name}" in store.types
    assert "sensor_msgs/msg/Image" in store.types  # the standard types stay


def _detection(store, class_id, label, score, box):
    detection_type = store.types["dragline_perception/msg/Detection"]
    return detection_type(class_id, label, score, *box)


def test_matched_object_array_cdr_round_trip():
    store = interfaces.register()
    types = store.types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=1_700_000_000, nanosec=123_456_789),
        frame_id="stereo_rig",
    )
    left = _detection(store, 3, "bucket", 0.875, (0.125, 0.25, 0.5, 0.75))
    right = _detection(store, 3, "bucket", 0.8125, (0.0625, 0.25, 0.4375, 0.75))
    matched = types["dragline_perception/msg/MatchedObject"](
        class_id=3,
        label="bucket",
        left=left,
        right=right,
        iou=0.6,
        left_angle_rad=1.9,
        right_angle_rad=0.7,
        range_m=84.25,
        range_sigma_m=1.5,
        perpendicular_distance_m=61.0,
    )
    other = types["dragline_perception/msg/MatchedObject"](
        7, "haul truck", left, right, 0.5, 1.2, 1.1, 150.0, 4.0, 149.0
    )
    message = types["dragline_perception/msg/MatchedObjectArray"](header, [matched, other])

    raw = store.serialize_cdr(message, "dragline_perception/msg/MatchedObjectArray")
    back = store.deserialize_cdr(raw, "dragline_perception/msg/MatchedObjectArray")

    assert back.header.stamp.sec == 1_700_000_000
    assert back.header.stamp.nanosec == 123_456_789
    assert back.header.frame_id == "stereo_rig"
    assert len(back.objects) == 2
    got = back.objects[0]
    assert (got.class_id, got.label) == (3, "bucket")
    assert (got.left.xmin, got.left.ymin, got.left.xmax, got.left.ymax) == (0.125, 0.25, 0.5, 0.75)
    assert (got.right.xmin, got.right.xmax) == (0.0625, 0.4375)
    assert got.left.score == 0.875 and got.right.score == 0.8125
    assert got.iou == pytest.approx(0.6, abs=1e-7)  # float32 on the wire
    assert (got.left_angle_rad, got.right_angle_rad) == (1.9, 0.7)  # float64: exact
    assert (got.range_m, got.range_sigma_m, got.perpendicular_distance_m) == (84.25, 1.5, 61.0)
    assert back.objects[1].label == "haul truck" and back.objects[1].range_m == 150.0
    assert bytes(store.serialize_cdr(back, "dragline_perception/msg/MatchedObjectArray")) == bytes(
        raw
    )
