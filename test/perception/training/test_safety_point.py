"""The safety operating point search and the per-class figures of an operating point."""

import numpy as np

from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.training.evaluate import (
    SAFETY_THRESHOLD_GRID,
    operating_point,
    safety_threshold,
)


def scenes():
    truth = [ImageAnnotation(f"s{i}", 100, 100, [[0, 0, 50, 50]], [i % 2]) for i in range(200)]
    detections = [
        ImageDetections(np.array([[0.0, 0, 50, 50]]), np.array([0.02 if i == 0 else 0.9]),
                        np.array([i % 2]))
        for i in range(200)
    ]  # fmt: skip
    return truth, detections


def test_grid_is_fine_below_five_percent_and_sorted():
    assert list(SAFETY_THRESHOLD_GRID) == sorted(set(SAFETY_THRESHOLD_GRID))
    assert SAFETY_THRESHOLD_GRID[0] == 0.001 and 0.049 in SAFETY_THRESHOLD_GRID
    assert SAFETY_THRESHOLD_GRID[-1] == 0.5


def test_safety_threshold_keeps_the_low_scoring_object():
    truth, detections = scenes()
    # all 200 detected only while the 0.02 detection is kept (>=: 0.02 itself counts)
    assert safety_threshold(truth, detections, target=1.0) == 0.02


def test_operating_point_reports_each_class():
    truth, detections = scenes()
    point = operating_point(truth, detections, 0.5)
    assert point["undetected"] == 1
    assert point["by_class"]["Blast Drill"]["objects"] == 100
    assert point["by_class"]["Blast Drill"]["detection_rate"] == 0.99
    assert point["by_class"]["Dozer"]["precision"] == 1.0
