"""The bundled model and its card agree: re-evaluating the model on the card's held-out
scenes gives the card's figures (the card is generated, this checks it is not stale), and the
exported backends give the bundled model's detections."""

import json
from pathlib import Path

import pytest
import torch

from dragline_perception.detection.detector import BUNDLED_MODEL, Detector
from dragline_perception.detection.model import load_model
from dragline_perception.training.evaluate import evaluate_detector, held_out_scenes

CARD = Path(BUNDLED_MODEL).with_name("model_card.json")


@pytest.fixture(scope="module")
def card():
    return json.loads(CARD.read_text())


def test_card_figures_are_the_models(card):
    torch.set_num_threads(2)
    held_out = card["held_out"]
    safety = held_out["safety_operating_point"]
    detector = Detector(load_model(BUNDLED_MODEL), "eager", "cpu")
    figures = evaluate_detector(
        detector,
        held_out_scenes(held_out["images"]),
        score_threshold=held_out["score_threshold"],
        iou_threshold=held_out["iou_threshold"],
        count_difficult=held_out["count_difficult"],
        progress=False,
        extra_thresholds=[t for t in [safety["score_threshold"]] if t is not None],
    )
    for key in ("map50", "detection_rate", "precision", "recall", "mean_class_accuracy"):
        assert figures[key] == pytest.approx(held_out[key], abs=2e-3), key
    assert figures["objects"] == held_out["objects"]
    # the safety operating point's test figures (its threshold was chosen on other scenes)
    threshold = safety["score_threshold"]
    if threshold is not None:
        (point,) = [p for p in figures["operating_points"] if p["score_threshold"] == threshold]
        for key in ("detection_rate", "precision", "recall"):
            assert point[key] == pytest.approx(safety["test"][key], abs=2e-3), key


def test_card_describes_the_training_run(card):
    training = card["training"]
    assert training["steps"] == load_model_step()
    assert card["model_file"].endswith("dragnet.pt")
    config = load_model(BUNDLED_MODEL).config
    assert training["model"]["width_multiplier"] == config.width_multiplier


def load_model_step() -> int:
    payload = torch.load(BUNDLED_MODEL, map_location="cpu", weights_only=True)
    return int(payload["step"])


def test_card_alarm_precision_is_the_models_and_meets_the_target(card):
    """The calibrated safety point's alarm figures re-evaluated (issue 24: an alarm precision
    of at least 80 % at a 99 % detection rate on the test scenes)."""
    from dataclasses import replace

    from dragline_perception.detection.postprocess import ScoreCalibration
    from dragline_perception.training.evaluate import ALARM_GROUP_IOU
    from dragline_perception.training.model_card import ALARM_PRECISION_TARGET

    torch.set_num_threads(2)
    held_out = card["held_out"]
    point = held_out["calibrated_safety_operating_point"]
    threshold = point["score_threshold"]
    assert threshold is not None
    detector = Detector(load_model(BUNDLED_MODEL), "eager", "cpu")
    settings = replace(
        detector.settings,
        calibration=ScoreCalibration.from_dict(point["calibration"]),
        score_threshold=point["post_processing_score_threshold"],
    )
    figures = evaluate_detector(
        detector, held_out_scenes(held_out["images"]), progress=False, settings=settings,
        extra_thresholds=[threshold], alarm_group_iou=ALARM_GROUP_IOU,
    )  # fmt: skip
    (found,) = [p for p in figures["operating_points"] if p["score_threshold"] == threshold]
    alarms = found["alarms"]
    assert alarms == point["test"]["alarms"]
    assert found["detection_rate"] == pytest.approx(point["test"]["detection_rate"], abs=1e-12)
    assert found["detection_rate"] >= 0.99
    assert alarms["mean_precision"] >= ALARM_PRECISION_TARGET
