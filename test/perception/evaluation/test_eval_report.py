"""Evaluation figures (PNG) and JSON summaries for model cards."""

import json

import numpy as np
import pytest

from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.detection.classes import CLASS_NAMES, NUM_CLASSES, class_id
from dragline_perception.evaluation import (
    PHASES,
    EvaluationError,
    VideoFrame,
    confusion_matrix,
    detection_rate_by_phase,
    plot_class_metrics,
    plot_confusion_matrix,
    to_json,
    voc_map,
    write_json,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DOZER = class_id("Dozer")
GRADER = class_id("Grader")


@pytest.fixture(scope="module")
def scored():
    """Every class once per image; one dozer taken for a grader, one bucket missed."""
    boxes = np.array([[10 * k, 0, 10 * k + 8, 8] for k in range(NUM_CLASSES)], float)
    labels = np.arange(NUM_CLASSES)
    truths = [ImageAnnotation(f"img{i}", 200, 100, boxes, labels) for i in range(2)]
    predicted = labels.copy()
    predicted[DOZER] = GRADER
    found = [
        ImageDetections(boxes, np.full(NUM_CLASSES, 0.9), predicted),
        ImageDetections(boxes[1:], np.full(NUM_CLASSES - 1, 0.8), labels[1:]),
    ]
    return voc_map(truths, found), confusion_matrix(truths, found)


def _assert_png(path):
    data = path.read_bytes()
    assert len(data) > 100 and data.startswith(PNG_SIGNATURE)


def test_confusion_matrix_png(scored, tmp_path):
    _, confusion = scored
    path = plot_confusion_matrix(confusion, tmp_path / "figures" / "confusion.png", dpi=40)
    assert path == tmp_path / "figures" / "confusion.png"
    _assert_png(path)


def test_class_metrics_png(scored, tmp_path):
    map_result, confusion = scored
    _assert_png(plot_class_metrics(tmp_path / "both.png", map_result, confusion, dpi=40))
    _assert_png(plot_class_metrics(tmp_path / "ap.png", map_result=map_result, dpi=40))
    with pytest.raises(EvaluationError, match="needs a map_result"):
        plot_class_metrics(tmp_path / "none.png")


def test_json_is_strict_and_plain(scored, tmp_path):
    map_result, confusion = scored
    card = json.loads(to_json(confusion))
    assert card["columns"][-1] == "Undetected" and len(card["matrix"]) == NUM_CLASSES
    assert card["num_objects"] == 36 and card["num_undetected"] == 1
    assert card["detection_rate"] == pytest.approx(35 / 36)
    assert type(card["mean_precision"]) is float
    assert card["classes"]["Dozer"]["accuracy"] == 0.5
    assert card["matrix"][DOZER][GRADER] == 1
    # As Python objects before JSON too: plain floats, no numpy scalars.
    assert type(confusion.as_dict()["accuracy"]) is float
    ap_card = json.loads(write_json(map_result, tmp_path / "cards" / "map.json").read_text())
    assert set(ap_card["classes"]) == set(CLASS_NAMES)
    assert ap_card["classes"]["Dozer"]["num_ground_truth"] == 2


def test_json_undefined_rates_are_null(tmp_path):
    empty = confusion_matrix(
        [ImageAnnotation("empty", 10, 10, np.zeros((0, 4)), [])],
        [ImageDetections(np.zeros((0, 4)), [], [])],
    )
    card = json.loads(to_json(empty))
    assert card["detection_rate"] is None and card["classes"]["Human"]["precision"] is None
    assert json.loads(to_json(voc_map([], [])))["mean_ap"] is None
    frame = VideoFrame(
        0.0,
        PHASES[0],
        ImageAnnotation("f0", 10, 10, [[0, 0, 5, 5]], [DOZER]),
        ImageDetections([[0, 0, 5, 5]], [0.9], [DOZER]),
    )
    phases = json.loads(to_json(detection_rate_by_phase([frame])))
    assert phases["phases"][0]["detection_rate"] == 1.0
    assert phases["phases"][1]["detection_rate"] is None
    assert phases["overall"]["objects"] == 1
