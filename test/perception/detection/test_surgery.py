"""Adding small anchors to a trained DragNet: the old anchors' outputs are unchanged, the new
ones start as copies of their nearest-ratio anchor, and training resumes from the result.

The reference is the unwidened model itself (exact equality, not a tolerance) and the row
layout of :mod:`dragline_perception.detection.heads`, worked out by hand below.
"""

import dataclasses

import pytest
import torch

from dragline_perception.detection.config import DragNetConfig
from dragline_perception.detection.model import (
    build_dragnet,
    feature_map_sizes,
    read_checkpoint,
    save_checkpoint,
)
from dragline_perception.errors import ConfigError
from dragline_perception.training import surgery
from dragline_perception.training.config import TrainConfig
from dragline_perception.training.train import make_optimizer, train

SIZE = 96
RATIOS = (0.5, 1.0, 2.0)


@pytest.fixture(scope="module")
def trained_checkpoint(tmp_path_factory):
    """A checkpoint after two real RMSProp steps, so that the optimizer has state."""
    torch.manual_seed(0)
    torch.set_num_threads(1)
    model = build_dragnet(DragNetConfig(input_size=SIZE, width_multiplier=0.25))
    optimizer = make_optimizer(model, TrainConfig(rms_epsilon=0.01))
    boxes = [torch.tensor([[0.2, 0.3, 0.5, 0.9]]), torch.tensor([[0.1, 0.1, 0.3, 0.3]])]
    labels = [torch.tensor([3]), torch.tensor([16])]
    for _ in range(2):
        loss = model.compute_loss(model(torch.rand(2, 3, SIZE, SIZE)), boxes, labels).total
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    path = tmp_path_factory.mktemp("surgery") / "run" / "checkpoint.pt"
    path.parent.mkdir()
    save_checkpoint(path, model, {"optimizer": optimizer.state_dict(), "step": 2, "seconds": 1.0})
    return path


def test_source_anchors_are_the_nearest_ratio_on_a_log_scale():
    # ratios 1/3, 1/2, 1, 2, 3: 0.5 -> 1/2 (index 1), 1 -> 1 (2), 2 -> 2 (3), 0.4 -> 1/3 (0:
    # |ln 1.2| < |ln 0.8|), 10 -> 3 (4)
    assert surgery.source_anchors((1 / 3, 0.5, 1.0, 2.0, 3.0), (0.5, 1.0, 2.0, 0.4, 10)) == [
        1, 2, 3, 0, 4,
    ]  # fmt: skip


def test_old_anchors_keep_their_outputs_and_new_ones_copy_their_source(trained_checkpoint):
    old_payload = read_checkpoint(trained_checkpoint)
    new_payload = surgery.add_small_anchors(old_payload, 0.1, RATIOS)
    old = build_dragnet(DragNetConfig.from_dict(old_payload["config"]))
    old.load_state_dict(old_payload["state_dict"])
    new = build_dragnet(DragNetConfig.from_dict(new_payload["config"]))
    new.load_state_dict(new_payload["state_dict"])
    assert new.config.small_anchor_ratios == RATIOS and new.config.small_anchor_scale == 0.1
    images = torch.rand(2, 3, SIZE, SIZE)
    with torch.no_grad():
        old_codes, old_logits = old.eval()(images)
        new_codes, new_logits = new.eval()(images)
    cells = feature_map_sizes(SIZE)[0] ** 2
    assert new_codes.shape[1] == old_codes.shape[1] + 3 * cells
    for old_out, new_out in ((old_codes, new_codes), (old_logits, new_logits)):
        # lowest layer: cell-major, 6 anchors per cell before, 9 after (the 6, then 3 small)
        old_lowest = old_out[:, : 6 * cells].reshape(2, cells, 6, -1)
        new_lowest = new_out[:, : 9 * cells].reshape(2, cells, 9, -1)
        assert torch.equal(new_lowest[:, :, :6], old_lowest)
        assert torch.equal(new_lowest[:, :, 6:], old_lowest[:, :, [1, 2, 3]])
        assert torch.equal(new_out[:, 9 * cells :], old_out[:, 6 * cells :])  # upper layers
    # RMSProp's state widened with the weights: it loads into the new model's optimizer
    optimizer = make_optimizer(new, TrainConfig(rms_epsilon=0.01))
    optimizer.load_state_dict(new_payload["optimizer"])
    assert new_payload["step"] == 2
    # the input is left as it was
    assert DragNetConfig.from_dict(old_payload["config"]).small_anchor_ratios == ()


def test_a_model_with_small_anchors_is_refused(trained_checkpoint):
    widened = surgery.add_small_anchors(read_checkpoint(trained_checkpoint), 0.1, RATIOS)
    with pytest.raises(ConfigError, match="already has small anchors"):
        surgery.add_small_anchors(widened, 0.1, RATIOS)
    with pytest.raises(ConfigError, match="at least one"):
        surgery.add_small_anchors(read_checkpoint(trained_checkpoint), 0.1, ())
    with pytest.raises(ConfigError, match="small_anchor_scale"):
        surgery.add_small_anchors(read_checkpoint(trained_checkpoint), 0.3, RATIOS)


def test_the_cli_writes_a_run_that_training_resumes(trained_checkpoint, tmp_path, capsys):
    run_dir = tmp_path / "small"
    assert surgery.main([str(trained_checkpoint), "--run-dir", str(run_dir)]) == 0
    assert "step 2" in capsys.readouterr().out
    assert surgery.main([str(trained_checkpoint), "--run-dir", str(run_dir)]) == 1  # no overwrite
    assert "exists" in capsys.readouterr().err
    model_cfg = dataclasses.replace(
        DragNetConfig(input_size=SIZE, width_multiplier=0.25), small_anchor_ratios=RATIOS
    )
    cfg = TrainConfig(
        steps=4, batch_size=2, rms_epsilon=0.01, scene_size=SIZE, device="cpu", threads=1,
        loader_workers=0, bn_recalibration_batches=1, log_every=1,
    )  # fmt: skip
    result = train(cfg, model_cfg, run_dir, progress=False)
    assert result.steps == 4  # from step 2, not from 0
    rows = (run_dir / "loss.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["3", "4"]
    # and without the small anchors in the config the run is refused, not silently rebuilt
    from dragline_perception.errors import ModelFileError

    with pytest.raises(ModelFileError, match="another model config"):
        train(dataclasses.replace(cfg, steps=5), DragNetConfig(input_size=SIZE,
              width_multiplier=0.25), run_dir, progress=False)  # fmt: skip
