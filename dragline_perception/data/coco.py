"""COCO detection JSON, read and written.

A file holds ``images`` (``id``, ``file_name``, ``width``, ``height``), ``annotations``
(``id``, ``image_id``, ``category_id``, ``bbox``, ``area``, ``iscrowd``) and ``categories``
(``id``, ``name``, ``supercategory``). ``bbox`` is ``[x, y, w, h]`` in COCO's continuous
0-based pixel frame, the frame of :class:`ImageAnnotation`, so the conversion is only
``xmax = x + w``, ``ymax = y + h`` (no half-pixel or one-pixel shift).

Writing numbers the categories ``class id + 1`` (COCO ids start at 1) with supercategory
``equipment``, ``formation`` or ``personnel``, images and annotations from 1, and adds a
non-standard ``"difficult": 0 | 1`` to each annotation (pycocotools ignores unknown keys).
Reading maps categories to our class ids **by name** (so any id numbering works); an
annotation is difficult if it says so or has ``iscrowd`` 1 (both mean "not scored").
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dragline_perception.data.annotations import AnnotationError, ImageAnnotation
from dragline_perception.detection.classes import (
    CLASS_NAMES,
    FORMATIONS,
    PERSONNEL,
    class_id,
)
from dragline_sim.files import write_text

__all__ = ["CocoFormatError", "from_coco", "read_coco", "to_coco", "write_coco"]


class CocoFormatError(AnnotationError):
    """A COCO JSON file that is malformed or whose content cannot be right."""


def _supercategory(name: str) -> str:
    if name in FORMATIONS:
        return "formation"
    return "personnel" if name in PERSONNEL else "equipment"


def to_coco(annotations: Sequence[ImageAnnotation]) -> dict[str, Any]:
    """The COCO detection dict of a list of annotations (image ids 1.. in list order)."""
    images, objects = [], []
    for image_id, annotation in enumerate(annotations, start=1):
        images.append(
            {
                "id": image_id,
                "file_name": annotation.filename,
                "width": annotation.width,
                "height": annotation.height,
            }
        )
        for box, label, hard in zip(
            annotation.boxes, annotation.labels, annotation.difficult, strict=True
        ):
            x, y = float(box[0]), float(box[1])
            w, h = float(box[2] - box[0]), float(box[3] - box[1])
            objects.append(
                {
                    "id": len(objects) + 1,
                    "image_id": image_id,
                    "category_id": int(label) + 1,
                    "bbox": [x, y, w, h],
                    "area": w * h,
                    "iscrowd": 0,
                    "difficult": int(bool(hard)),
                }
            )
    categories = [
        {"id": i + 1, "name": name, "supercategory": _supercategory(name)}
        for i, name in enumerate(CLASS_NAMES)
    ]
    return {"images": images, "annotations": objects, "categories": categories}


def write_coco(annotations: Sequence[ImageAnnotation], path: str | Path) -> Path:
    """Write :func:`to_coco` as JSON to ``path``; returns the path."""
    path = Path(path)
    write_text(path, json.dumps(to_coco(annotations), indent=1) + "\n", encoding="utf-8")
    return path


def _field(record: Mapping[str, Any], key: str, kind: type | tuple[type, ...], where: str):
    if not isinstance(record, Mapping):
        raise CocoFormatError(f"{where}: is not a JSON object")
    if key not in record:
        raise CocoFormatError(f"{where}: missing {key!r}")
    value = record[key]
    if not isinstance(value, kind) or isinstance(value, bool):
        raise CocoFormatError(f"{where}: {key!r} has the wrong type: {value!r}")
    return value


def _list(data: Mapping[str, Any], key: str, source: str) -> list:
    return _field(data, key, list, source)


def _categories(data: Mapping[str, Any], source: str) -> dict[int, int]:
    """COCO category id -> our class id, by name."""
    mapping = {}
    for index, category in enumerate(_list(data, "categories", source)):
        where = f"{source}: categories[{index}]"
        name = _field(category, "name", str, where)
        try:
            mapping[_field(category, "id", int, where)] = class_id(name)
        except KeyError:
            raise CocoFormatError(
                f"{where}: unknown class name {name!r}; the label map has {list(CLASS_NAMES)}"
            ) from None
    return mapping


def from_coco(data: Mapping[str, Any], source: str = "<coco>") -> list[ImageAnnotation]:
    """Annotations of a COCO detection dict, one per image in ``images`` order.

    ``source`` (a file name) prefixes every error message. Raises :class:`CocoFormatError`
    for a missing or mistyped field, a category name not in :data:`CLASS_NAMES`, an
    annotation of an unknown image or category, or a box that is empty or outside its image.
    """
    if not isinstance(data, Mapping):
        raise CocoFormatError(f"{source}: top level is not a JSON object")
    categories = _categories(data, source)
    images: dict[int, tuple[str, int, int]] = {}
    for index, image in enumerate(_list(data, "images", source)):
        where = f"{source}: images[{index}]"
        image_id = _field(image, "id", int, where)
        if image_id in images:
            raise CocoFormatError(f"{where}: duplicate image id {image_id}")
        width, height = (_field(image, key, int, where) for key in ("width", "height"))
        if width <= 0 or height <= 0:
            raise CocoFormatError(f"{where}: image size {width}x{height} is not positive")
        images[image_id] = (_field(image, "file_name", str, where), width, height)
    rows: dict[int, list[tuple[list[float], int, bool]]] = {i: [] for i in images}
    for index, obj in enumerate(_list(data, "annotations", source)):
        where = f"{source}: annotations[{index}]"
        image_id = _field(obj, "image_id", int, where)
        category = _field(obj, "category_id", int, where)
        if image_id not in images:
            raise CocoFormatError(f"{where}: image_id {image_id} is not in 'images'")
        if category not in categories:
            raise CocoFormatError(f"{where}: category_id {category} is not in 'categories'")
        bbox = _field(obj, "bbox", list, where)
        if len(bbox) != 4 or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) for v in bbox
        ):
            raise CocoFormatError(f"{where}: bbox must be 4 finite numbers [x, y, w, h]: {bbox}")
        x, y, w, h = (float(v) for v in bbox)
        _, width, height = images[image_id]
        if not (
            w > 0
            and h > 0
            and x >= 0
            and y >= 0
            and x + w <= width + 1e-6
            and y + h <= height + 1e-6
        ):
            raise CocoFormatError(
                f"{where}: bbox [x, y, w, h] = {bbox} is empty or outside the "
                f"{width}x{height} image {image_id}"
            )
        hard = bool(obj.get("difficult", 0)) or bool(obj.get("iscrowd", 0))
        rows[image_id].append(
            ([x, y, min(x + w, width), min(y + h, height)], categories[category], hard)
        )
    result = []
    for image_id, (file_name, width, height) in images.items():
        entries = rows[image_id]
        boxes = np.array([e[0] for e in entries], dtype=np.float64).reshape(-1, 4)
        labels = np.array([e[1] for e in entries], dtype=np.int64)
        difficult = np.array([e[2] for e in entries], dtype=bool)
        result.append(ImageAnnotation(file_name, width, height, boxes, labels, difficult))
    return result


def read_coco(path: str | Path) -> list[ImageAnnotation]:
    """Read a COCO detection JSON file; errors name the file and the record."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise CocoFormatError(f"{path}: not valid JSON: {err}") from err
    return from_coco(data, source=str(path))
