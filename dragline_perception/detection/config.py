"""DragNet's configuration: every knob of thesis Tables 4.2 and 4.3 in one dataclass.

Defaults are the thesis's values unless a comment says otherwise. Loaded from and saved to
TOML (``[model]`` table) and stored inside every checkpoint, so a saved model rebuilds itself.
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

from dragline_perception.detection.classes import CLASS_NAMES
from dragline_perception.errors import ConfigError

__all__ = ["DragNetConfig"]


@dataclass(frozen=True)
class DragNetConfig:
    """Model, matching, loss and post-processing settings.

    Attributes:
        input_size: square network input in pixels (300 by default, as SSD300).
        width_multiplier: MobileNet depth multiplier (Table 4.2: 1.0).
        min_depth: smallest channel count (Table 4.2: 16).
        activation: "relu6" (default), "relu" or "none" (Table 5.2's transfer functions).
        bn_decay, bn_eps: batch-norm moving-average decay and epsilon (Table 4.2).
        class_names: the label map (18 classes).
        min_scale, max_scale, aspect_ratios: anchors (Table 4.2).
        small_anchor_scale, small_anchor_ratios: extra boxes of this scale (below
            min_scale), one per ratio, on the lowest feature map; no ratios (the default):
            none, Liu et al.'s layout. See :mod:`dragline_perception.detection.anchors`.
        similarity: "iou" or "ioa" matcher (Table 5.2's similarity calculator).
        match_threshold, unmatched_threshold: matcher thresholds (Table 4.2: 0.5, 0.5).
        box_scale_factors: box-coder scales (TF OD API SSD default 10, 10, 5, 5).
        localization_weight: alpha of eq. 4.23 (Table 4.3: 1.0).
        classification_weight: Table 4.3: 1.0.
        negatives_per_positive, min_negatives: hard-negative mining (SSD: 3 per positive).
        nms_iou_threshold: 0.6 (Table 4.3).
        score_threshold: the detector's default post-processing threshold: a detection is
            kept when its score is ``>=`` this (the one convention everywhere:
            :class:`~dragline_perception.detection.postprocess.PostprocessSettings`,
            ``ImageDetections.above``, the evaluation). Table 4.3 has 1e-8, which keeps every
            anchor; 0.01 here, the floor evaluation sweeps from. An operating threshold (the
            node's or replay's ``score_threshold``) is passed to post-processing with
            ``PostprocessSettings.at(threshold)``.
        max_detections, max_detections_per_class: 100, 100 (Table 4.3).
    """

    input_size: int = 300
    width_multiplier: float = 1.0
    min_depth: int = 16
    activation: str = "relu6"
    bn_decay: float = 0.9997
    bn_eps: float = 0.001
    class_names: tuple[str, ...] = CLASS_NAMES
    min_scale: float = 0.2
    max_scale: float = 0.95
    aspect_ratios: tuple[float, ...] = (1 / 3, 0.5, 1.0, 2.0, 3.0)
    small_anchor_scale: float = 0.1
    small_anchor_ratios: tuple[float, ...] = ()
    similarity: str = "iou"
    match_threshold: float = 0.5
    unmatched_threshold: float = 0.5
    box_scale_factors: tuple[float, ...] = (10.0, 10.0, 5.0, 5.0)
    localization_weight: float = 1.0
    classification_weight: float = 1.0
    negatives_per_positive: float = 3.0
    min_negatives: int = 0
    nms_iou_threshold: float = 0.6
    score_threshold: float = 0.01
    max_detections: int = 100
    max_detections_per_class: int = 100

    def __post_init__(self) -> None:
        object.__setattr__(self, "class_names", tuple(self.class_names))
        object.__setattr__(self, "aspect_ratios", tuple(float(a) for a in self.aspect_ratios))
        object.__setattr__(
            self, "small_anchor_ratios", tuple(float(a) for a in self.small_anchor_ratios)
        )
        object.__setattr__(
            self, "box_scale_factors", tuple(float(s) for s in self.box_scale_factors)
        )
        self.validate()

    @property
    def num_classes(self) -> int:
        return len(self.class_names)

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad value."""
        checks = [
            (self.input_size >= 32, "input_size must be at least 32 px"),
            (0 < self.width_multiplier <= 4, "width_multiplier must be in (0, 4]"),
            (self.min_depth >= 1, "min_depth must be >= 1"),
            (self.activation in ("relu6", "relu", "none"), "activation: relu6, relu or none"),
            (0 < self.bn_decay < 1, "bn_decay must be in (0, 1)"),
            (self.bn_eps > 0, "bn_eps must be > 0"),
            (len(self.class_names) >= 1, "class_names must not be empty"),
            (0 < self.min_scale <= self.max_scale <= 1, "need 0 < min_scale <= max_scale <= 1"),
            (all(a > 0 for a in self.aspect_ratios), "aspect_ratios must be > 0"),
            (all(a > 0 for a in self.small_anchor_ratios), "small_anchor_ratios must be > 0"),
            (
                not self.small_anchor_ratios or 0 < self.small_anchor_scale < self.min_scale,
                "small_anchor_scale must be in (0, min_scale)",
            ),
            (self.similarity in ("iou", "ioa"), "similarity must be 'iou' or 'ioa'"),
            (
                0 <= self.unmatched_threshold <= self.match_threshold <= 1,
                "need 0 <= unmatched_threshold <= match_threshold <= 1",
            ),
            (len(self.box_scale_factors) == 4, "box_scale_factors needs 4 values"),
            (self.localization_weight >= 0, "localization_weight must be >= 0"),
            (self.classification_weight >= 0, "classification_weight must be >= 0"),
            (self.negatives_per_positive >= 0, "negatives_per_positive must be >= 0"),
            (0 < self.nms_iou_threshold <= 1, "nms_iou_threshold must be in (0, 1]"),
            (0 <= self.score_threshold < 1, "score_threshold must be in [0, 1)"),
            (self.max_detections >= 1, "max_detections must be >= 1"),
            (self.max_detections_per_class >= 1, "max_detections_per_class must be >= 1"),
        ]
        for ok, message in checks:
            if not ok:
                raise ConfigError(f"DragNet config: {message} (got {self!r})")

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        for key, value in data.items():
            if isinstance(value, tuple):
                data[key] = list(value)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DragNetConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"DragNet config: unknown keys {unknown}; known: {sorted(known)}")
        try:
            return cls(**data)
        except TypeError as err:
            raise ConfigError(f"DragNet config: {err}") from err

    @classmethod
    def from_toml(cls, path: str | Path) -> DragNetConfig:
        """Read the ``[model]`` table of a TOML file."""
        try:
            with open(path, "rb") as handle:
                document = tomllib.load(handle)
        except (OSError, tomllib.TOMLDecodeError) as err:
            raise ConfigError(f"cannot read model config {path}: {err}") from err
        return cls.from_dict(document.get("model", {}))
