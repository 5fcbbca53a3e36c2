"""Ranging accuracy: scoring rules, the geometry's floor with true boxes, the bundled model."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from stereo_bag_helpers import SMALL_RIG, TruthDetector, small_cycle

from dragline_perception.bags.accuracy import evaluate_ranging, main, score_pair
from dragline_perception.bags.ground_truth import frame_truth
from dragline_perception.bags.sample import SAMPLE_BAG, write_sample_bag
from dragline_perception.data.annotations import ImageDetections
from dragline_perception.data.stereo_scenes import cycle_frames
from dragline_perception.detection.classes import class_id
from dragline_perception.detection.detector import BUNDLED_MODEL
from dragline_perception.pipeline import RangedObject, StereoResult
from dragline_perception.ranging.triangulation import try_triangulate

FRAMES = 20


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)
    cv2.setNumThreads(1)


def _result(frame, boxes: dict[str, list], classes: list[int]) -> StereoResult:
    """A result with one match per class: ``boxes[side][i]`` matched left i with right i."""
    detections = {
        side: ImageDetections(np.array(boxes[side], float), np.ones(len(classes)), classes)
        for side in ("left", "right")
    }
    objects = [
        RangedObject(c, i, i, 0.9, try_triangulate(1.5, 1.5, 20.0)) for i, c in enumerate(classes)
    ]
    return StereoResult(frame.left_stamp_ns, detections["left"], detections["right"],
                        (160, 120), (160, 120), objects)


def test_a_match_is_correct_only_on_the_same_object_of_the_same_class() -> None:
    frame = frame_truth(next(iter(cycle_frames(SMALL_RIG, small_cycle(FRAMES)))))
    seen = [o for o in frame.objects if o.left and o.right and o.left.visible_box
            and o.right.visible_box]
    first = seen[0]
    left, right = list(first.left.visible_box), list(first.right.visible_box)
    wrong_class = class_id("Grader")
    elsewhere = [0.0, 0.0, 1.0, 1.0]
    result = _result(
        frame,
        {"left": [left, left, left, elsewhere], "right": [right, right, elsewhere, right]},
        [first.class_id, first.class_id, wrong_class, first.class_id],
    )
    verdicts = score_pair(frame, result)
    assert verdicts[0].correct and verdicts[0].object_id == first.object_id
    assert verdicts[0].range_error_pct is not None
    assert not verdicts[1].correct  # the object was taken by the first match
    assert not verdicts[2].correct and not verdicts[3].correct
    formation = _result(frame, {"left": [left], "right": [right]}, [class_id("Fmn_A")])
    assert score_pair(frame, formation) == [None]


def test_true_boxes_give_the_geometry_floor(tmp_path: Path) -> None:
    """With perfect boxes every match is right and the range error is the sensor noise and
    silhouette asymmetry alone; the epipolar matcher finds more objects than plain IoU."""
    bag = write_sample_bag(tmp_path / "bag", SMALL_RIG, small_cycle(FRAMES), images="png").path
    report = evaluate_ranging(bag, TruthDetector(SMALL_RIG, small_cycle(FRAMES)))
    assert report["pairs"] == FRAMES and report["pairs_without_truth"] == 0
    iou, epipolar = report["matchers"]["iou"], report["matchers"]["epipolar"]
    for figures in (iou, epipolar):
        assert figures["match_precision"] == 1.0
        assert figures["median_range_error_pct"] < 0.5
        assert set(figures["recall_by_phase"]) <= {
            "pre-load swing", "loading", "hoisting", "post-load swing", "dumping"
        }
    assert epipolar["match_recall"] > iou["match_recall"] > 0.2


def test_ranging_accuracy_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0 and "--bag" in capsys.readouterr().out


@pytest.mark.skipif(
    not BUNDLED_MODEL.exists(), reason=f"the bundled model {BUNDLED_MODEL} is not trained yet"
)
def test_bundled_model_meets_the_acceptance_figures_on_the_committed_sample(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Acceptance: median range error <= 1 % and match precision >= 99 % on the sample."""
    assert main(["--bag", str(SAMPLE_BAG), "--threads", "1"]) == 0
    report = json.loads(capsys.readouterr().out)
    for name in ("iou", "epipolar"):
        figures = report["matchers"][name]
        assert figures["median_range_error_pct"] <= 1.0, (name, figures)
        assert figures["match_precision"] >= 0.99, (name, figures)
        assert figures["match_recall"] > 0.3, (name, figures)
