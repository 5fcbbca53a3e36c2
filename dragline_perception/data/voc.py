r"""Pascal VOC XML annotations, read and written the way LabelImg writes them (thesis 4.3.1).

LabelImg (the tool the thesis labelled its images with) writes one file per image::

    <annotation>
    \t<folder>images</folder>
    \t<filename>000001.png</filename>
    \t<path>/abs/path/images/000001.png</path>
    \t<source>
    \t\t<database>Unknown</database>
    \t</source>
    \t<size>
    \t\t<width>300</width>
    \t\t<height>300</height>
    \t\t<depth>3</depth>
    \t</size>
    \t<segmented>0</segmented>
    \t<object>
    \t\t<name>Dozer</name>
    \t\t<pose>Unspecified</pose>
    \t\t<truncated>0</truncated>
    \t\t<difficult>0</difficult>
    \t\t<bndbox>
    \t\t\t<xmin>12</xmin> <ymin>..</ymin> <xmax>..</xmax> <ymax>..</ymax>
    \t\t</bndbox>
    \t</object>
    </annotation>

(no XML declaration, tab indentation, one ``<object>`` per box). LabelImg sets
``truncated`` to 1 when the box touches the image border (``xmin == 1``, ``ymin == 1``,
``xmax == width`` or ``ymax == height``); so does :func:`to_voc_xml`.

Coordinates. VOC boxes are integer, 1-based, *inclusive* pixel indices: ``xmin=1, xmax=W``
is the whole width, and a one-pixel box has ``xmin == xmax``. Pixel index ``i`` (1-based)
covers the continuous interval ``[i - 1, i)`` of :class:`ImageAnnotation`'s 0-based frame, so

    reading: ``xmin_px = xmin_voc - 1``, ``xmax_px = xmax_voc`` (the same for y);
    writing: ``xmin_voc = floor(xmin_px) + 1``, ``xmax_voc = ceil(xmax_px)``,

the smallest whole-pixel box covering the continuous one. Boxes on whole pixels (every box
the synthetic generator makes) round-trip exactly. (LabelImg itself stores its 0-based
continuous corners truncated to integers, clamping the minimum to 1; read this way, its boxes
are off by at most one pixel, the ambiguity every VOC reader lives with.)
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dragline_perception.data.annotations import AnnotationError, ImageAnnotation
from dragline_perception.detection.classes import CLASS_NAMES, class_id
from dragline_sim.files import write_text

__all__ = [
    "VocFormatError",
    "parse_voc",
    "pixel_box_to_voc",
    "read_voc",
    "read_voc_folder",
    "to_voc_xml",
    "voc_box_to_pixel",
    "write_voc",
]

_EPS = 1e-6  # coordinates this close to a whole pixel count as on it


class VocFormatError(AnnotationError):
    """A VOC XML file that is malformed or whose content cannot be right."""


def voc_box_to_pixel(xmin: float, ymin: float, xmax: float, ymax: float) -> np.ndarray:
    """VOC 1-based inclusive corners -> ``(4,)`` float64 continuous 0-based ``[min, max)``."""
    return np.array([xmin - 1.0, ymin - 1.0, xmax, ymax], dtype=np.float64)


def pixel_box_to_voc(box: Sequence[float] | np.ndarray) -> tuple[int, int, int, int]:
    """Continuous 0-based ``(xmin, ymin, xmax, ymax)`` -> VOC 1-based inclusive integers.

    The result is the smallest whole-pixel box that covers ``box`` (values within 1e-6 of a
    whole number count as whole).
    """
    xmin, ymin, xmax, ymax = (float(v) for v in box)
    return (
        math.floor(xmin + _EPS) + 1,
        math.floor(ymin + _EPS) + 1,
        math.ceil(xmax - _EPS),
        math.ceil(ymax - _EPS),
    )


def _sub(parent: ET.Element, tag: str, text: str | None = None) -> ET.Element:
    element = ET.SubElement(parent, tag)
    if text is not None:
        element.text = text
    return element


def to_voc_xml(
    annotation: ImageAnnotation,
    *,
    folder: str = "images",
    image_path: str | Path | None = None,
    depth: int = 3,
) -> str:
    """The LabelImg VOC XML text of one annotation (``<path>`` only if ``image_path`` given)."""
    root = ET.Element("annotation")
    _sub(root, "folder", folder)
    _sub(root, "filename", annotation.filename)
    if image_path is not None:
        _sub(root, "path", str(image_path))
    _sub(_sub(root, "source"), "database", "Unknown")
    size = _sub(root, "size")
    _sub(size, "width", str(annotation.width))
    _sub(size, "height", str(annotation.height))
    _sub(size, "depth", str(depth))
    _sub(root, "segmented", "0")
    for box, label, hard in zip(
        annotation.boxes, annotation.labels, annotation.difficult, strict=True
    ):
        xmin, ymin, xmax, ymax = pixel_box_to_voc(box)
        touches = xmin == 1 or ymin == 1 or xmax == annotation.width or ymax == annotation.height
        obj = _sub(root, "object")
        _sub(obj, "name", CLASS_NAMES[int(label)])
        _sub(obj, "pose", "Unspecified")
        _sub(obj, "truncated", "1" if touches else "0")
        _sub(obj, "difficult", "1" if hard else "0")
        bndbox = _sub(obj, "bndbox")
        for tag, value in zip(
            ("xmin", "ymin", "xmax", "ymax"), (xmin, ymin, xmax, ymax), strict=True
        ):
            _sub(bndbox, tag, str(value))
    ET.indent(root, space="\t")
    return ET.tostring(root, encoding="unicode") + "\n"


def write_voc(
    annotation: ImageAnnotation,
    path: str | Path,
    *,
    folder: str = "images",
    image_path: str | Path | None = None,
    depth: int = 3,
) -> Path:
    """Write :func:`to_voc_xml` to ``path`` (UTF-8); returns the path."""
    path = Path(path)
    write_text(path, to_voc_xml(annotation, folder=folder, image_path=image_path, depth=depth))
    return path


def _text(element: ET.Element, tag: str, where: str) -> str:
    child = element.find(tag)
    if child is None or child.text is None or not child.text.strip():
        raise VocFormatError(f"{where}: missing <{tag}>")
    return child.text.strip()


def _number(element: ET.Element, tag: str, where: str) -> float:
    text = _text(element, tag, where)
    try:
        value = float(text)
    except ValueError:
        raise VocFormatError(f"{where}: <{tag}> is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise VocFormatError(f"{where}: <{tag}> is not finite: {text!r}")
    return value


def _read_object(obj: ET.Element, index: int, width: int, height: int, source: str):
    where = f"{source}: object {index}"
    name = _text(obj, "name", where)
    where = f"{source}: object {index} ({name!r})"
    try:
        label = class_id(name)
    except KeyError:
        raise VocFormatError(
            f"{where}: unknown class name; the label map has {list(CLASS_NAMES)}"
        ) from None
    bndbox = obj.find("bndbox")
    if bndbox is None:
        raise VocFormatError(f"{where}: missing <bndbox>")
    corners = [_number(bndbox, tag, where) for tag in ("xmin", "ymin", "xmax", "ymax")]
    box = voc_box_to_pixel(*corners)
    if not (0 <= box[0] < box[2] <= width and 0 <= box[1] < box[3] <= height):
        raise VocFormatError(
            f"{where}: box xmin,ymin,xmax,ymax = {corners} is empty or outside the "
            f"{width}x{height} image (VOC needs 1 <= xmin <= xmax <= width, the same for y)"
        )
    difficult = False
    if obj.find("difficult") is not None:
        flag = _number(obj, "difficult", where)
        if flag not in (0.0, 1.0):
            raise VocFormatError(f"{where}: <difficult> must be 0 or 1, got {flag:g}")
        difficult = flag == 1.0
    return box, label, difficult


def parse_voc(text: str | bytes, source: str = "<string>") -> ImageAnnotation:
    """Parse VOC XML text; ``source`` (a file name) prefixes every error message.

    ``<filename>``, ``<size>`` (``<width>``, ``<height>``) and, per object, ``<name>`` (a
    class of :data:`CLASS_NAMES`) and ``<bndbox>`` are required; ``<difficult>`` defaults to
    0; other fields are ignored. Raises :class:`VocFormatError`.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise VocFormatError(f"{source}: not well-formed XML: {err}") from err
    if root.tag != "annotation":
        raise VocFormatError(f"{source}: root element is <{root.tag}>, not <annotation>")
    filename = _text(root, "filename", source)
    size = root.find("size")
    if size is None:
        raise VocFormatError(f"{source}: missing <size>")
    width, height = (_number(size, tag, f"{source}: <size>") for tag in ("width", "height"))
    if width != int(width) or height != int(height) or width <= 0 or height <= 0:
        raise VocFormatError(f"{source}: image size {width:g}x{height:g} is not positive whole")
    rows = [
        _read_object(obj, i, int(width), int(height), source)
        for i, obj in enumerate(root.findall("object"))
    ]
    boxes = np.array([r[0] for r in rows], dtype=np.float64).reshape(-1, 4)
    labels = np.array([r[1] for r in rows], dtype=np.int64)
    difficult = np.array([r[2] for r in rows], dtype=bool)
    return ImageAnnotation(filename, int(width), int(height), boxes, labels, difficult)


def read_voc(path: str | Path) -> ImageAnnotation:
    """Read one VOC XML file; errors name the file and the object."""
    path = Path(path)
    return parse_voc(path.read_bytes(), source=str(path))


def read_voc_folder(folder: str | Path, pattern: str = "*.xml") -> list[ImageAnnotation]:
    """Read every file matching ``pattern`` in ``folder``, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder}: not a folder of VOC annotations")
    return [read_voc(path) for path in sorted(folder.glob(pattern))]
