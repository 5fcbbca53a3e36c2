"""COCO detection JSON: field layout, [x, y, w, h] boxes, mapping by name, round trips, errors."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from dragline_perception.data.annotations import AnnotationError, ImageAnnotation
from dragline_perception.data.coco import (
    CocoFormatError,
    from_coco,
    read_coco,
    to_coco,
    write_coco,
)
from dragline_perception.detection.classes import CLASS_NAMES, class_id


def _annotations() -> list[ImageAnnotation]:
    return [
        ImageAnnotation(
            "000000.png",
            300,
            200,
            [[0, 0, 300, 120], [10.5, 20.25, 60.5, 90.0]],
            [class_id("Fmn_A"), class_id("Loader")],
            [False, True],
        ),
        ImageAnnotation("000001.png", 64, 64, np.zeros((0, 4)), []),
    ]


def _valid() -> dict:
    """A small hand-written COCO file whose category ids are not ours."""
    return {
        "images": [{"id": 40, "file_name": "x.jpg", "width": 100, "height": 50}],
        "annotations": [
            {"id": 1, "image_id": 40, "category_id": 7, "bbox": [10, 5, 20, 30], "iscrowd": 0},
            {"id": 2, "image_id": 40, "category_id": 3, "bbox": [0, 0, 100, 50], "iscrowd": 1},
        ],
        "categories": [{"id": 7, "name": "Dozer"}, {"id": 3, "name": "Fmn_E"}],
    }


def test_layout_and_xywh_boxes() -> None:
    data = to_coco(_annotations())
    assert data["images"] == [
        {"id": 1, "file_name": "000000.png", "width": 300, "height": 200},
        {"id": 2, "file_name": "000001.png", "width": 64, "height": 64},
    ]
    first, second = data["annotations"]
    assert first == {"id": 1, "image_id": 1, "category_id": class_id("Fmn_A") + 1,
                     "bbox": [0.0, 0.0, 300.0, 120.0], "area": 36000.0, "iscrowd": 0,
                     "difficult": 0}  # fmt: skip
    assert second["bbox"] == [10.5, 20.25, 50.0, 69.75]
    assert second["area"] == pytest.approx(50.0 * 69.75)
    assert second["difficult"] == 1
    assert [c["name"] for c in data["categories"]] == list(CLASS_NAMES)
    assert [c["id"] for c in data["categories"]] == list(range(1, 19))
    supercategory = {c["name"]: c["supercategory"] for c in data["categories"]}
    assert supercategory["Fmn_H"] == "formation" and supercategory["Human"] == "personnel"
    assert supercategory["Dragline Bucket"] == "equipment"
    json.dumps(data)  # plain JSON types only


def test_round_trip_is_exact(tmp_path) -> None:
    original = _annotations()
    back = read_coco(write_coco(original, tmp_path / "set.json"))
    assert len(back) == len(original)
    for a, b in zip(original, back, strict=True):
        assert (a.filename, a.width, a.height) == (b.filename, b.width, b.height)
        assert np.array_equal(a.boxes, b.boxes)
        assert np.array_equal(a.labels, b.labels)
        assert np.array_equal(a.difficult, b.difficult)


def test_categories_map_by_name_and_iscrowd_is_difficult() -> None:
    (annotation,) = from_coco(_valid())
    assert annotation.filename == "x.jpg" and (annotation.width, annotation.height) == (100, 50)
    assert list(annotation.labels) == [class_id("Dozer"), class_id("Fmn_E")]
    assert annotation.boxes.tolist() == [[10, 5, 30, 35], [0, 0, 100, 50]]
    assert list(annotation.difficult) == [False, True]


def _broken(change) -> dict:
    data = copy.deepcopy(_valid())
    change(data)
    return data


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["categories"][0].update(name="Tractor"),
         r"f\.json: categories\[0\]: unknown class name 'Tractor'"),
        (lambda d: d["annotations"][0].update(bbox=[1, 2, 3]),
         r"annotations\[0\]: bbox must be 4 finite numbers"),
        (lambda d: d["annotations"][0].update(bbox=[1, 2, "3", 4]),
         r"annotations\[0\]: bbox must be 4 finite numbers"),
        (lambda d: d["annotations"][1].update(bbox=[10, 5, 0, 30]),
         r"annotations\[1\]: bbox .* is empty or outside the 100x50 image 40"),
        (lambda d: d["annotations"][1].update(bbox=[90, 5, 20, 30]), r"outside the 100x50"),
        (lambda d: d["annotations"][0].update(image_id=41), r"image_id 41 is not in 'images'"),
        (lambda d: d["annotations"][0].update(category_id=1),
         r"category_id 1 is not in 'categories'"),
        (lambda d: d["annotations"][0].pop("bbox"), r"annotations\[0\]: missing 'bbox'"),
        (lambda d: d["images"][0].update(width="100"), r"images\[0\]: 'width' has the wrong"),
        (lambda d: d["images"].append(dict(d["images"][0])), r"duplicate image id 40"),
        (lambda d: d.pop("categories"), r"f\.json: missing 'categories'"),
    ],
)  # fmt: skip
def test_bad_content_raises_naming_the_record(change, message: str) -> None:
    with pytest.raises(CocoFormatError, match=message):
        from_coco(_broken(change), source="f.json")


def test_bad_files_raise(tmp_path) -> None:
    path = tmp_path / "bad.json"
    path.write_text("{not json")
    with pytest.raises(CocoFormatError, match=r"bad\.json: not valid JSON"):
        read_coco(path)
    with pytest.raises(CocoFormatError, match="top level is not a JSON object"):
        from_coco([])  # type: ignore[arg-type]
    assert issubclass(CocoFormatError, AnnotationError)
