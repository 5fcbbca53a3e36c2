"""PipelineConfig and build_pipeline: one threshold, reaching post-processing; a new config
makes a new pipeline on the same loaded network."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dragline_perception.config import PipelineConfig
from dragline_perception.detection.config import DragNetConfig
from dragline_perception.detection.detector import Detector
from dragline_perception.detection.model import build_dragnet
from dragline_perception.errors import ConfigError
from dragline_perception.pipeline import StereoFrame, build_pipeline


@pytest.fixture(scope="module")
def detector() -> Detector:
    torch.manual_seed(0)
    torch.set_num_threads(1)
    model = build_dragnet(DragNetConfig(input_size=64, width_multiplier=0.25))
    return Detector(model, "eager", "cpu")


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("score_threshold", 1.5, "score_threshold must be in"),
        ("backend", "tensorrt", "backend must be one of"),
        ("matcher", "sift", "matcher must be one of"),
        ("baseline_m", 0.0, "baseline_m must be a positive"),
        ("input_size", 16, "input_size must be 0"),
    ],
)
def test_bad_values_are_refused_naming_the_field(field, value, message) -> None:
    with pytest.raises(ConfigError, match=message):
        PipelineConfig(**{field: value})


def test_the_score_threshold_reaches_post_processing(detector) -> None:
    assert detector.settings.score_threshold == pytest.approx(0.01)  # the checkpoint's
    pipeline = build_pipeline(PipelineConfig(score_threshold=0.3), detector)
    assert pipeline.detector.settings.score_threshold == 0.3
    assert detector.settings.score_threshold == pytest.approx(0.01)  # not changed in place
    images = [np.random.default_rng(1).integers(0, 255, (48, 64, 3), dtype=np.uint8)] * 2
    low = build_pipeline(PipelineConfig(score_threshold=0.0), detector).detect(images)[0]
    high = pipeline.detect(images)[0]
    assert len(high) == int((low.scores > 0.3).sum())  # same detections, one threshold


def test_reconfigured_keeps_the_network_and_leaves_the_old_pipeline(detector) -> None:
    first = build_pipeline(PipelineConfig(iou_threshold=0.5), detector)
    second = first.reconfigured(PipelineConfig(iou_threshold=0.2, score_threshold=0.9))
    assert second is not first and second.detector.model is first.detector.model
    assert first.config.iou_threshold == 0.5 and second.config.iou_threshold == 0.2
    assert first.detector.settings.score_threshold == 0.5
    frame = StereoFrame(np.zeros((48, 64, 3), np.uint8), np.zeros((48, 64, 3), np.uint8), 1.3, 1.2)
    assert second.process(frame).objects == []  # nothing scores 0.9 on a black image


def test_config_from_node_values_ignores_other_keys() -> None:
    config = PipelineConfig.from_values({"matcher": "epipolar", "sync_slop_s": 0.1})
    assert config.matcher == "epipolar" and config.same_model(PipelineConfig())
    assert not config.same_model(PipelineConfig(input_size=128))
