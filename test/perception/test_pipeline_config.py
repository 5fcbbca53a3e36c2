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


def test_the_card_calibration_reaches_post_processing(tmp_path) -> None:
    """score_calibration="card" loads the bundled card's calibration; the pipeline's scores
    are then the card's calibrated scores (checked against ScoreCalibration's own formula)."""
    import json

    from dragline_perception.detection.detector import BUNDLED_MODEL, load_detector
    from dragline_perception.detection.postprocess import ScoreCalibration

    card = json.loads(BUNDLED_MODEL.with_name("model_card.json").read_text())
    expected = ScoreCalibration.from_dict(
        card["held_out"]["calibrated_safety_operating_point"]["calibration"]
    )
    config = PipelineConfig(backend="eager", num_threads=1, score_calibration="card",
                            score_threshold=0.0)  # fmt: skip
    calibrated = load_detector(config)
    assert calibrated.settings.calibration == expected
    raw = load_detector(PipelineConfig(backend="eager", num_threads=1, score_threshold=0.0))
    assert raw.settings.calibration is None
    image = np.random.default_rng(2).integers(0, 255, (300, 300, 3), dtype=np.uint8)
    _, logits = raw.raw_outputs([image])
    best = calibrated.detect([image])[0]
    assert best.scores[0] == pytest.approx(float(expected.scores(logits).max()), rel=1e-5)
    # a file of its own, and files that hold none
    own = tmp_path / "calibration.json"
    own.write_text(json.dumps(expected.to_dict()))
    assert load_detector(config.with_values({"score_calibration": str(own)})).settings \
        .calibration == expected  # fmt: skip
    from dragline_perception.errors import ModelFileError

    (tmp_path / "bad.json").write_text('{"slopes": [1.0]')
    (tmp_path / "short.json").write_text('{"slopes": [1.0], "intercepts": [0.0]}')
    for name, message in (("missing.json", "cannot read"), ("bad.json", "cannot read"),
                          ("short.json", "calibrates 1 classes")):  # fmt: skip
        with pytest.raises(ModelFileError, match=message):
            load_detector(config.with_values({"score_calibration": str(tmp_path / name)}))
