"""A tiny DragNet trained for a few hundred steps learns: loss falls and it finds a new object.

Real training (the same `train` function and RMSProp loop the bundled model used) on a small
LabelImg VOC folder of one clearly drawn haul truck per image over one formation, then
detection in scenes it never saw, checked against their exact ground-truth boxes.
"""

import numpy as np
import pytest
import torch

from dragline_perception.data.synthetic import (
    PlacedObject,
    SceneLayout,
    TerrainRegion,
    render_layout,
)
from dragline_perception.data.voc import write_voc
from dragline_perception.detection.classes import class_id
from dragline_perception.detection.config import DragNetConfig
from dragline_perception.detection.detector import Detector
from dragline_perception.detection.model import load_model
from dragline_perception.evaluation.box_ops import pairwise_iou
from dragline_perception.training.config import TrainConfig
from dragline_perception.training.train import train

SIZE = 128
TRUCK = class_id("Haul Truck")
TERRAIN = class_id("Fmn_B")


def truck_scene(rng: np.random.Generator, name: str):
    height = rng.uniform(0.35, 0.6) * SIZE
    centre = (rng.uniform(0.35, 0.65) * SIZE, rng.uniform(0.4, 0.6) * SIZE)
    layout = SceneLayout(
        terrain=(TerrainRegion(TERRAIN, int(rng.integers(1 << 30))),),
        objects=(PlacedObject(TRUCK, centre, height, mirror=bool(rng.integers(2))),),
    )
    return render_layout(layout, SIZE, SIZE, filename=name)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    import cv2

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("tiny")
    (root / "images").mkdir()
    (root / "annotations").mkdir()
    rng = np.random.default_rng(0)
    for i in range(48):
        image, annotation = truck_scene(rng, f"{i:03d}.png")
        cv2.imwrite(str(root / "images" / annotation.filename), image[:, :, ::-1])
        write_voc(annotation, root / "annotations" / f"{i:03d}.xml")
    model_cfg = DragNetConfig(input_size=SIZE, width_multiplier=0.25)
    train_cfg = TrainConfig(
        steps=300,
        batch_size=8,
        rms_epsilon=0.01,
        data=str(root),
        augmentations=("hflip",),
        max_augmentations_per_batch=1,
        checkpoint_every=100,
        log_every=10,
        bn_recalibration_batches=6,
        device="cpu",
        threads=1,
        loader_workers=0,
    )
    result = train(train_cfg, model_cfg, root / "run", progress=False)
    return result


def test_loss_falls_well_below_its_start(trained):
    import csv

    with (trained.run_dir / "loss.csv").open() as handle:
        totals = [float(row["total"]) for row in csv.DictReader(handle)]
    first, last = np.mean(totals[:2]), np.mean(totals[-3:])
    assert last < 0.5 * first, (first, last)  # the thesis's verification test asks for 70 %
    assert (trained.run_dir / "loss.png").stat().st_size > 0
    assert (trained.run_dir / "checkpoint.pt").exists()


def test_detects_a_truck_in_scenes_it_never_saw(trained):
    detector = Detector(load_model(trained.model_path), "eager", "cpu")
    rng = np.random.default_rng(12345)  # other seeds than the training folder
    found = 0
    for i in range(6):
        image, annotation = truck_scene(rng, f"new{i}.png")
        detections = detector.detect([image])[0]
        trucks = detections.labels == TRUCK
        if trucks.any():
            best = np.argmax(np.where(trucks, detections.scores, -1))
            truth = annotation.boxes[annotation.labels == TRUCK]
            iou = pairwise_iou(detections.boxes[best : best + 1], truth)[0, 0]
            found += bool(iou >= 0.5 and detections.scores[best] >= 0.3)
    assert found >= 5, f"found the truck in {found} of 6 new scenes"


def test_training_resumes_from_its_checkpoint(trained):
    # Same folder, more steps: continues from step 300, appends to the log.
    import dataclasses
    import tomllib

    config = tomllib.loads((trained.run_dir / "config.toml").read_text())
    model_cfg = DragNetConfig.from_dict(config["model"])
    train_cfg = dataclasses.replace(
        TrainConfig.from_dict(config["train"]), steps=310, bn_recalibration_batches=1
    )
    resumed = train(train_cfg, model_cfg, trained.run_dir, progress=False)
    assert resumed.steps == 310
    rows = (trained.run_dir / "loss.csv").read_text().splitlines()
    assert rows[-1].startswith("310,") and rows[-2].startswith("300,")


def test_learning_rate_schedule_by_hand():
    """Staircase decay (Table 4.3's form) and the cool-down factor from its step on: with
    0.004, 0.95 every 2000 steps and a tenth from 27,000, step 26,999 has 0.004 * 0.95**13
    and step 27,000 a tenth of the same; a cool-down step of 0 never fires."""
    from dragline_perception.errors import ConfigError
    from dragline_perception.training.train import learning_rate

    cfg = TrainConfig(learning_rate=0.004, lr_decay_steps=2000, lr_cooldown_step=27000)
    assert learning_rate(cfg, 0) == pytest.approx(0.004)
    assert learning_rate(cfg, 26999) == pytest.approx(0.004 * 0.95**13)
    assert learning_rate(cfg, 27000) == pytest.approx(0.0004 * 0.95**13)
    assert learning_rate(cfg, 29000) == pytest.approx(0.0004 * 0.95**14)
    plain = TrainConfig(learning_rate=0.004, lr_decay_steps=2000)
    assert learning_rate(plain, 40000) == pytest.approx(0.004 * 0.95**20)
    with pytest.raises(ConfigError, match="lr_cooldown_factor"):
        TrainConfig(lr_cooldown_factor=0.0)
