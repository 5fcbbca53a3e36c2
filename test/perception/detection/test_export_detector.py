"""Exported DragNet (TorchScript; ONNX in OpenCV DNN, an independent runtime) against eager."""

import numpy as np
import pytest
import torch

from dragline_perception.detection.config import DragNetConfig
from dragline_perception.detection.detector import Detector
from dragline_perception.detection.model import build_dragnet, load_model, save_checkpoint
from dragline_perception.errors import ModelFileError


@pytest.fixture(scope="module")
def small_model():
    torch.manual_seed(0)
    model = build_dragnet(DragNetConfig(width_multiplier=0.25, input_size=96)).eval()
    # Non-trivial batch-norm statistics, so an export that dropped them would differ.
    for module in model.modules():
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.1, 0.1)
            module.running_var.uniform_(0.5, 1.5)
    return model


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(3)
    return [rng.integers(0, 256, (120, 160, 3), dtype=np.uint8) for _ in range(2)]


@pytest.mark.parametrize("backend", ["torchscript", "opencv"])
def test_exported_outputs_and_detections_equal_eager(small_model, frames, backend):
    eager = Detector(small_model, "eager", "cpu")
    other = Detector(small_model, backend, "cpu")
    ref_codes, ref_logits = eager.raw_outputs(frames)
    codes, logits = other.raw_outputs(frames)
    assert torch.allclose(codes, ref_codes, atol=1e-4)
    assert torch.allclose(logits, ref_logits, atol=1e-4)
    for a, b in zip(eager.detect(frames), other.detect(frames), strict=True):
        top = min(len(a), 10)
        assert np.allclose(a.scores[:top], b.scores[:top], atol=1e-4)
        assert np.array_equal(a.labels[:top], b.labels[:top])
        assert np.allclose(a.boxes[:top], b.boxes[:top], atol=1e-2)  # pixels


def test_detections_are_in_pixels_of_each_image(small_model, frames):
    detections = Detector(small_model, "eager", "cpu").detect(frames)
    for d in detections:
        assert np.all(d.boxes[:, [0, 2]] <= 160 + 1e-6)
        assert np.all(d.boxes[:, [1, 3]] <= 120 + 1e-6)
        assert np.all(np.diff(d.scores) <= 0)


def test_checkpoint_round_trip_and_bad_files(small_model, frames, tmp_path):
    path = tmp_path / "m.pt"
    save_checkpoint(path, small_model)
    loaded = load_model(path)
    with torch.no_grad():
        batch = torch.zeros(1, 3, 96, 96)
        assert torch.equal(loaded(batch)[1], small_model(batch)[1])
    broken = tmp_path / "broken.pt"
    broken.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(ModelFileError, match="cannot read model file"):
        load_model(broken)
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "missing.pt")
    other = tmp_path / "other.pt"
    torch.save({"weights": 1}, other)
    with pytest.raises(ModelFileError, match="not a DragNet checkpoint"):
        load_model(other)
