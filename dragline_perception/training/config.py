"""Training settings (thesis Table 4.3), read from the ``[train]`` table of a TOML file."""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from dragline_perception.errors import ConfigError

__all__ = ["TrainConfig"]


@dataclass(frozen=True)
class TrainConfig:
    """How to train. Defaults are Table 4.3's unless a comment says otherwise.

    Attributes:
        steps: optimizer steps to reach (a resumed run continues up to this).
        batch_size: images per step (Table 4.3: 10).
        learning_rate: RMSProp's global rate (0.004).
        rms_decay: decay of the mean squared gradient (TF's RMSProp decay, 0.9).
        momentum: 0.9.
        rms_epsilon: 1.0 (Table 4.3 "momentum_epsilon").
        weight_decay: L2 weight on convolution kernels (Table 4.2: 4e-5).
        lr_decay_factor, lr_decay_steps: staircase exponential decay (0.95 every 800720
            steps: Table 4.3; at our step counts it never fires unless set lower).
        lr_cooldown_step, lr_cooldown_factor: from step ``lr_cooldown_step`` on (0: never),
            the rate is also multiplied by ``lr_cooldown_factor`` (beyond Table 4.3: the
            usual final drop of a long run; the bundled model's, MODEL_CARD.md).
        augmentations: names enabled; each batch uses 0 to ``max_augmentations_per_batch``
            of them at random (default: the thesis's Model 2: flips, random crop, noise).
        data: ``"synthetic"`` (procedural scenes, seeds from ``seed``) or a folder of
            LabelImg VOC XML files with their images.
        scene_size: synthetic scene size in pixels (square).
        seed: seeds scenes, augmentation and initial weights.
        checkpoint_every, log_every: in steps.
        bn_recalibration_batches: batches used to re-estimate batch-norm statistics before
            the final model is written (needed because decay 0.9997 barely moves them in a
            short run).
        device: "auto" (CUDA when present), "cpu" or "cuda".
        threads: torch CPU threads (0: torch's default).
        loader_workers: processes generating batches ahead of the optimizer.
    """

    steps: int = 2000
    batch_size: int = 10
    learning_rate: float = 0.004
    rms_decay: float = 0.9
    momentum: float = 0.9
    rms_epsilon: float = 1.0
    weight_decay: float = 4e-5
    lr_decay_factor: float = 0.95
    lr_decay_steps: int = 800720
    lr_cooldown_step: int = 0
    lr_cooldown_factor: float = 0.1
    augmentations: tuple[str, ...] = ("hflip", "random_crop", "salt_and_pepper")
    max_augmentations_per_batch: int = 2
    data: str = "synthetic"
    scene_size: int = 300
    seed: int = 0
    checkpoint_every: int = 200
    log_every: int = 10
    bn_recalibration_batches: int = 20
    device: str = "auto"
    threads: int = 0
    loader_workers: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "augmentations", tuple(self.augmentations))
        checks = [
            (self.steps >= 1, "steps must be >= 1"),
            (self.batch_size >= 1, "batch_size must be >= 1"),
            (self.learning_rate > 0, "learning_rate must be > 0"),
            (0 <= self.rms_decay < 1, "rms_decay must be in [0, 1)"),
            (0 <= self.momentum < 1, "momentum must be in [0, 1)"),
            (self.rms_epsilon > 0, "rms_epsilon must be > 0"),
            (self.weight_decay >= 0, "weight_decay must be >= 0"),
            (0 < self.lr_decay_factor <= 1, "lr_decay_factor must be in (0, 1]"),
            (self.lr_decay_steps >= 1, "lr_decay_steps must be >= 1"),
            (self.lr_cooldown_step >= 0, "lr_cooldown_step must be >= 0"),
            (0 < self.lr_cooldown_factor <= 1, "lr_cooldown_factor must be in (0, 1]"),
            (self.max_augmentations_per_batch >= 0, "max_augmentations_per_batch must be >= 0"),
            (self.scene_size >= 32, "scene_size must be >= 32"),
            (self.checkpoint_every >= 1, "checkpoint_every must be >= 1"),
            (self.log_every >= 1, "log_every must be >= 1"),
            (self.bn_recalibration_batches >= 0, "bn_recalibration_batches must be >= 0"),
            (self.device in ("auto", "cpu", "cuda"), "device must be auto, cpu or cuda"),
            (self.threads >= 0, "threads must be >= 0"),
            (self.loader_workers >= 0, "loader_workers must be >= 0"),
        ]
        for ok, message in checks:
            if not ok:
                raise ConfigError(f"train config: {message} (got {self!r})")

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["augmentations"] = list(self.augmentations)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"train config: unknown keys {unknown}; known: {sorted(known)}")
        try:
            return cls(**data)
        except TypeError as err:
            raise ConfigError(f"train config: {err}") from err

    @classmethod
    def from_toml(cls, path: str | Path) -> TrainConfig:
        try:
            with open(path, "rb") as handle:
                document = tomllib.load(handle)
        except (OSError, tomllib.TOMLDecodeError) as err:
            raise ConfigError(f"cannot read training config {path}: {err}") from err
        return cls.from_dict(document.get("train", {}))
