"""The one configuration of the stereo pipeline: model, backend, threads, threshold, matcher, rig.

:class:`PipelineConfig` is what :func:`dragline_perception.pipeline.build_pipeline` builds a
pipeline from, for the ``detector`` node (from its parameters), bag replay, the demo and the
accuracy tools alike. It is frozen: the node makes a new one when a parameter changes and
swaps in the pipeline built from it, never changing a pipeline another thread is running.

``score_threshold`` is the only score threshold of the pipeline: it is handed to the
detector's post-processing (the checkpoint's own 0.01 is for offline scoring), so what the
node publishes is exactly what survives post-processing.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from dragline_perception.errors import ConfigError

__all__ = [
    "BACKENDS",
    "DEVICES",
    "FIELDS",
    "MATCHERS",
    "MODEL_FIELDS",
    "PipelineConfig",
    "cpu_threads",
]

BACKENDS = ("auto", "eager", "torchscript", "opencv")
"""``auto``: the fastest of the backends tried at build time (see ``build_pipeline``)."""
DEVICES = ("auto", "cpu", "cuda")
MATCHERS = ("iou", "epipolar")
MODEL_FIELDS = (
    "model_path", "backend", "device", "num_threads", "input_size", "score_calibration",
)  # fmt: skip
"""Fields that need the network loaded again; a change of any other field reuses it."""


@dataclass(frozen=True)
class PipelineConfig:
    """Everything a stereo pipeline is built from. Lengths in metres, angles in radians.

    Attributes:
        model_path: DragNet checkpoint; ``""``: the bundled model.
        backend: one of :data:`BACKENDS`.
        device: for the eager backend: ``auto``, ``cpu`` or ``cuda``.
        num_threads: torch / OpenCV CPU threads (process-wide); 0: all cores but one, which
            is left to DDS and image decoding.
        input_size: square network input, pixels; 0: the checkpoint's.
        score_calibration: ``""``: raw sigmoid scores; ``"card"``: the per-class calibration
            in the model's card (``model_card.json`` beside the checkpoint), whose scores the
            card's calibrated safety operating point is a threshold on; or the path of a
            JSON file holding ``{"slopes": [...], "intercepts": [...]}`` or such a card.
        score_threshold: detections scoring below it are dropped, in post-processing (on
            calibrated scores when ``score_calibration`` is set).
        iou_threshold: least IoU of a left/right match.
        matcher: "iou" (the thesis's) or "epipolar".
        min_range_m, max_range_m: the ranges the epipolar matcher searches.
        baseline_m: distance between the two cameras (thesis x).
        angle_sigma_rad: one standard deviation of each tilt sensor reading.
        centre_sigma_px: one standard deviation of a box centre, pixels (with intrinsics).
        min_convergence_rad: rays converging by less than this are rejected.
    """

    model_path: str = ""
    backend: str = "auto"
    device: str = "auto"
    num_threads: int = 0
    input_size: int = 0
    score_calibration: str = ""
    score_threshold: float = 0.5
    iou_threshold: float = 0.5
    matcher: str = "iou"
    min_range_m: float = 5.0
    max_range_m: float = 2000.0
    baseline_m: float = 10.0
    angle_sigma_rad: float = math.radians(0.1)
    centre_sigma_px: float = 2.0
    min_convergence_rad: float = 1e-3

    def __post_init__(self) -> None:
        object.__setattr__(self, "model_path", str(self.model_path or ""))
        object.__setattr__(self, "score_calibration", str(self.score_calibration or ""))
        checks = [
            (self.backend in BACKENDS, f"backend must be one of {BACKENDS}, got {self.backend!r}"),
            (self.device in DEVICES, f"device must be one of {DEVICES}, got {self.device!r}"),
            (self.num_threads >= 0, f"num_threads must be >= 0, got {self.num_threads}"),
            (
                self.input_size == 0 or self.input_size >= 32,
                f"input_size must be 0 (the checkpoint's) or >= 32, got {self.input_size}",
            ),
            (
                0 <= self.score_threshold <= 1,
                f"score_threshold must be in [0, 1], got {self.score_threshold}",
            ),
            (
                0 < self.iou_threshold <= 1,
                f"iou_threshold must be in (0, 1], got {self.iou_threshold}",
            ),
            (self.matcher in MATCHERS, f"matcher must be one of {MATCHERS}, got {self.matcher!r}"),
            (0 < self.min_range_m < self.max_range_m, "need 0 < min_range_m < max_range_m"),
            (
                math.isfinite(self.baseline_m) and self.baseline_m > 0,
                f"baseline_m must be a positive length, got {self.baseline_m}",
            ),
            (
                self.angle_sigma_rad >= 0 and self.centre_sigma_px >= 0,
                "angle_sigma_rad and centre_sigma_px must be >= 0",
            ),
        ]
        for ok, message in checks:
            if not ok:
                raise ConfigError(message)

    @property
    def model_file(self) -> Path | None:
        """The checkpoint to load; None: the bundled model."""
        return Path(self.model_path) if self.model_path else None

    def same_model(self, other: PipelineConfig) -> bool:
        """Whether ``other`` runs the same loaded network (only :data:`MODEL_FIELDS` count)."""
        return all(getattr(self, name) == getattr(other, name) for name in MODEL_FIELDS)

    def with_values(self, values: dict[str, Any]) -> PipelineConfig:
        """A copy with the fields named in ``values`` replaced; other keys are ignored."""
        known = {f.name for f in fields(self)}
        return replace(self, **{k: v for k, v in values.items() if k in known})

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> PipelineConfig:
        """The config of a mapping with (at least) the field names, e.g. node parameters."""
        return cls().with_values(values)


FIELDS = tuple(f.name for f in fields(PipelineConfig))


def cpu_threads(requested: int) -> int:
    """``requested`` CPU threads, or for 0 all cores but one (left to DDS and decoding)."""
    if requested > 0:
        return requested
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, (cores or 1) - 1)
