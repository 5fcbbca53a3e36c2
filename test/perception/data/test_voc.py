"""Pascal VOC XML as LabelImg writes it: layout, 1-based coordinates, round trips, errors."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from dragline_perception.data.annotations import AnnotationError, ImageAnnotation
from dragline_perception.data.voc import (
    VocFormatError,
    parse_voc,
    pixel_box_to_voc,
    read_voc,
    read_voc_folder,
    to_voc_xml,
    voc_box_to_pixel,
    write_voc,
)
from dragline_perception.detection.classes import class_id

# What LabelImg 1.8 saves for one box (tabs, no XML declaration, verified attribute).
LABELIMG_FILE = """<annotation verified="yes">
\t<folder>images</folder>
\t<filename>pit_0042.jpg</filename>
\t<path>C:/data/images/pit_0042.jpg</path>
\t<source>
\t\t<database>Unknown</database>
\t</source>
\t<size>
\t\t<width>640</width>
\t\t<height>480</height>
\t\t<depth>3</depth>
\t</size>
\t<segmented>0</segmented>
\t<object>
\t\t<name>Haul Truck</name>
\t\t<pose>Unspecified</pose>
\t\t<truncated>0</truncated>
\t\t<difficult>1</difficult>
\t\t<bndbox>
\t\t\t<xmin>101</xmin>
\t\t\t<ymin>52</ymin>
\t\t\t<xmax>300</xmax>
\t\t\t<ymax>240</ymax>
\t\t</bndbox>
\t</object>
\t<object>
\t\t<name>Fmn_J</name>
\t\t<pose>Unspecified</pose>
\t\t<truncated>1</truncated>
\t\t<difficult>0</difficult>
\t\t<bndbox>
\t\t\t<xmin>1</xmin>
\t\t\t<ymin>200</ymin>
\t\t\t<xmax>640</xmax>
\t\t\t<ymax>480</ymax>
\t\t</bndbox>
\t</object>
</annotation>
"""


def _annotation() -> ImageAnnotation:
    return ImageAnnotation(
        "000007.png",
        120,
        80,
        boxes=[[0, 0, 120, 80], [10, 20, 11, 21], [30, 5, 70, 60]],
        labels=[class_id("Fmn_C"), class_id("Human"), class_id("Dragline Bucket")],
        difficult=[False, True, False],
    )


def _bad(obj: str) -> str:
    """A LabelImg file for a 100x50 image with one object element replaced."""
    head = LABELIMG_FILE.split("<object>")[0].replace("640", "100").replace("480", "50")
    return head + obj + "</annotation>"


def test_labelimg_file_reads_as_0_based_continuous_boxes() -> None:
    annotation = parse_voc(LABELIMG_FILE)
    assert (annotation.filename, annotation.width, annotation.height) == ("pit_0042.jpg", 640, 480)
    assert list(annotation.labels) == [class_id("Haul Truck"), class_id("Fmn_J")]
    assert annotation.boxes.tolist() == [[100, 51, 300, 240], [0, 199, 640, 480]]
    assert list(annotation.difficult) == [True, False]


def test_written_xml_has_labelimg_elements_in_labelimg_order() -> None:
    text = to_voc_xml(_annotation(), folder="images", image_path="/d/images/000007.png")
    assert text.startswith("<annotation>\n\t<folder>images</folder>\n")  # no declaration, tabs
    root = ET.fromstring(text)
    assert [c.tag for c in root] == [
        "folder", "filename", "path", "source", "size", "segmented", "object", "object", "object"
    ]  # fmt: skip
    assert root.findtext("filename") == "000007.png"
    assert root.findtext("path") == "/d/images/000007.png"
    assert root.findtext("source/database") == "Unknown"
    assert [root.findtext(f"size/{t}") for t in ("width", "height", "depth")] == ["120", "80", "3"]
    assert root.findtext("segmented") == "0"
    objects = root.findall("object")
    assert [c.tag for c in objects[0]] == ["name", "pose", "truncated", "difficult", "bndbox"]
    assert [c.tag for c in objects[0].find("bndbox")] == ["xmin", "ymin", "xmax", "ymax"]
    assert [o.findtext("name") for o in objects] == ["Fmn_C", "Human", "Dragline Bucket"]
    assert {o.findtext("pose") for o in objects} == {"Unspecified"}
    assert [o.findtext("difficult") for o in objects] == ["0", "1", "0"]
    # LabelImg: truncated when the box touches the border (xmin or ymin 1, xmax W, ymax H).
    assert [o.findtext("truncated") for o in objects] == ["1", "0", "0"]
    corners = [[int(o.findtext(f"bndbox/{t}")) for t in ("xmin", "ymin", "xmax", "ymax")]
               for o in objects]  # fmt: skip
    assert corners == [[1, 1, 120, 80], [11, 21, 11, 21], [31, 6, 70, 60]]
    assert "<path>" not in to_voc_xml(_annotation())


@pytest.mark.parametrize(
    ("pixel", "voc"),
    [
        ((0, 0, 1, 1), (1, 1, 1, 1)),  # one pixel: xmin == xmax in VOC
        ((0, 0, 640, 480), (1, 1, 640, 480)),  # the whole image
        ((9, 19, 30, 41), (10, 20, 30, 41)),
        ((9.2, 19.7, 29.1, 40.999999999), (10, 20, 30, 41)),  # covering whole-pixel box
    ],
)
def test_pixel_voc_conversion(pixel, voc) -> None:
    assert pixel_box_to_voc(pixel) == voc
    if all(float(v).is_integer() for v in pixel):
        assert tuple(voc_box_to_pixel(*voc)) == pixel


def test_round_trip_of_whole_pixel_boxes_is_exact(tmp_path) -> None:
    rng = np.random.default_rng(0)
    corners = np.sort(rng.integers(0, 200, (50, 2, 2)), axis=1)
    corners[:, 1] += 1  # max > min
    boxes = np.stack([corners[:, 0, 0], corners[:, 0, 1], corners[:, 1, 0], corners[:, 1, 1]], 1)
    original = ImageAnnotation(
        "a.png", 201, 201, boxes, rng.integers(0, 18, 50), rng.random(50) < 0.3
    )
    back = read_voc(write_voc(original, tmp_path / "a.xml", image_path=tmp_path / "a.png"))
    assert back.filename == "a.png" and (back.width, back.height) == (201, 201)
    assert np.array_equal(back.boxes, original.boxes)
    assert np.array_equal(back.labels, original.labels)
    assert np.array_equal(back.difficult, original.difficult)


def test_empty_annotation_round_trips() -> None:
    empty = ImageAnnotation("e.png", 10, 10, np.zeros((0, 4)), [])
    back = parse_voc(to_voc_xml(empty))
    assert len(back) == 0 and back.boxes.shape == (0, 4)


def test_difficult_may_be_missing() -> None:
    obj = "<object><name>Dozer</name><bndbox><xmin>1</xmin><ymin>1</ymin>"
    obj += "<xmax>5</xmax><ymax>5</ymax></bndbox></object>"
    assert list(parse_voc(_bad(obj)).difficult) == [False]


@pytest.mark.parametrize(
    ("obj", "message"),
    [
        ("<object><name>Dozer</name><bndbox><xmin>1</xmin><ymin>1</ymin><ymax>5</ymax>"
         "</bndbox></object>", r"bad\.xml: object 0 \('Dozer'\): missing <xmax>"),
        ("<object><name>Tractor</name><bndbox><xmin>1</xmin><ymin>1</ymin><xmax>5</xmax>"
         "<ymax>5</ymax></bndbox></object>", r"object 0 \('Tractor'\): unknown class name"),
        ("<object><name>Dozer</name><bndbox><xmin>1</xmin><ymin>one</ymin><xmax>5</xmax>"
         "<ymax>5</ymax></bndbox></object>", r"<ymin> is not a number: 'one'"),
        ("<object><name>Dozer</name><bndbox><xmin>1</xmin><ymin>1</ymin><xmax>101</xmax>"
         "<ymax>5</ymax></bndbox></object>", r"outside the 100x50 image"),
        ("<object><name>Dozer</name><bndbox><xmin>0</xmin><ymin>1</ymin><xmax>5</xmax>"
         "<ymax>5</ymax></bndbox></object>", r"outside the 100x50 image"),
        ("<object><name>Dozer</name><bndbox><xmin>9</xmin><ymin>1</ymin><xmax>5</xmax>"
         "<ymax>5</ymax></bndbox></object>", r"is empty or outside"),
        ("<object><name>Dozer</name></object>", r"object 0 \('Dozer'\): missing <bndbox>"),
        ("<object><pose>Unspecified</pose></object>", r"object 0: missing <name>"),
        ("<object><name>Dozer</name><difficult>2</difficult><bndbox><xmin>1</xmin>"
         "<ymin>1</ymin><xmax>5</xmax><ymax>5</ymax></bndbox></object>", r"must be 0 or 1"),
    ],
)  # fmt: skip
def test_bad_objects_raise_naming_file_and_object(obj: str, message: str) -> None:
    with pytest.raises(VocFormatError, match=message):
        parse_voc(_bad(obj), source="bad.xml")


def test_bad_files_raise(tmp_path) -> None:
    path = tmp_path / "broken.xml"
    path.write_text("<annotation><filename>x</filename>")
    with pytest.raises(VocFormatError, match=r"broken\.xml: not well-formed XML"):
        read_voc(path)
    with pytest.raises(VocFormatError, match=r"missing <size>"):
        parse_voc("<annotation><filename>x.png</filename></annotation>")
    with pytest.raises(VocFormatError, match=r"<size>: missing <height>"):
        parse_voc("<annotation><filename>x</filename><size><width>4</width></size></annotation>")
    with pytest.raises(VocFormatError, match=r"root element is <doc>"):
        parse_voc("<doc/>")
    assert issubclass(VocFormatError, AnnotationError)


def test_read_folder_sorted_by_name(tmp_path) -> None:
    for name in ("b", "a", "c"):
        annotation = ImageAnnotation(f"{name}.png", 8, 8, [[0, 0, 4, 4]], [class_id("Dozer")])
        write_voc(annotation, tmp_path / f"{name}.xml")
    (tmp_path / "notes.txt").write_text("not an annotation")
    assert [a.filename for a in read_voc_folder(tmp_path)] == ["a.png", "b.png", "c.png"]
    with pytest.raises(NotADirectoryError, match="not a folder"):
        read_voc_folder(tmp_path / "missing")
