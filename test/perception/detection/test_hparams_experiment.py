"""The Table 4.4 experiment command trains all six variants, scores them on the same
held-out scenes, plots the comparison, and skips finished variants when run again."""

import json

import torch

from dragline_perception.detection.config import DragNetConfig
from dragline_perception.training.config import TrainConfig
from dragline_perception.training.experiment import EXPERIMENT, run_experiment


def test_six_variants_trained_scored_plotted_and_resumed(tmp_path):
    torch.set_num_threads(1)
    model_cfg = DragNetConfig(input_size=64, width_multiplier=0.25)
    train_cfg = TrainConfig(
        steps=2, batch_size=2, scene_size=64, log_every=1, checkpoint_every=1,
        bn_recalibration_batches=1, device="cpu", loader_workers=0, threads=1,
    )
    rows = run_experiment(tmp_path, model_cfg, train_cfg, eval_count=3, progress=False)
    assert [r["name"] for r in rows] == list(EXPERIMENT)
    assert all(r["steps"] == 2 and 0.0 <= r["map50"] <= 1.0 for r in rows)
    configs = [json.loads((tmp_path / "results.json").read_text())[i]["changes"] for i in range(6)]
    assert {"activation": "none"} in configs and {"similarity": "ioa"} in configs
    assert (tmp_path / "hparams.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    stamp = {p: p.stat().st_mtime_ns for p in tmp_path.glob("*/model.pt")}
    assert run_experiment(tmp_path, model_cfg, train_cfg, eval_count=3, progress=False) == rows
    assert {p: p.stat().st_mtime_ns for p in tmp_path.glob("*/model.pt")} == stamp
