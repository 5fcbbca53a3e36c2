"""Every parameter of the ``detector`` node, in one table: type, default, units, whether it may
change at runtime, and its ``rcl_interfaces/ParameterDescriptor``.

The node declares exactly :data:`PARAMETERS`; ``detector --help`` prints the same table, so the
help cannot drift from the code. Parameters marked *runtime* may be set while the node runs
(thresholds, rate limit, tilt fallbacks, ...); the others are read-only (rclpy refuses a change)
and take effect through ``--ros-args -p name:=value`` or ``parameter_overrides``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)

from dragline_perception.config import BACKENDS, DEVICES, FIELDS, PipelineConfig

__all__ = [
    "PARAMETERS",
    "ParameterSpec",
    "check_value",
    "parameters_help",
    "pipeline_config",
    "spec",
]

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}
_BIG = 1e12


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: name, default (its type is the parameter's), description with units.

    ``choices`` restricts a string; ``low``/``high`` bound a number (inclusive).
    """

    name: str
    default: bool | int | float | str
    description: str
    runtime: bool = False
    choices: tuple[str, ...] = ()
    low: float | None = None
    high: float | None = None

    def descriptor(self) -> ParameterDescriptor:
        descriptor = ParameterDescriptor(
            name=self.name,
            type=_TYPES[type(self.default)],
            description=self.description,
            read_only=not self.runtime,
        )
        if self.choices:
            descriptor.additional_constraints = "one of: " + ", ".join(self.choices)
        if isinstance(self.default, float) and (self.low is not None or self.high is not None):
            descriptor.floating_point_range = [
                FloatingPointRange(
                    from_value=-_BIG if self.low is None else float(self.low),
                    to_value=_BIG if self.high is None else float(self.high),
                    step=0.0,
                )
            ]
        elif isinstance(self.default, int) and not isinstance(self.default, bool):
            if self.low is not None or self.high is not None:
                descriptor.integer_range = [
                    IntegerRange(
                        from_value=int(-(2**31) if self.low is None else self.low),
                        to_value=int(2**31 - 1 if self.high is None else self.high),
                        step=0,
                    )
                ]
        return descriptor


def _settings_default(name: str) -> Any:
    return {f.name: f.default for f in fields(PipelineConfig)}[name]


PARAMETERS: tuple[ParameterSpec, ...] = (
    # Inputs
    ParameterSpec("left_image_topic", "/camera/left/image_raw", "left camera sensor_msgs/Image"),
    ParameterSpec("right_image_topic", "/camera/right/image_raw", "right camera sensor_msgs/Image"),
    ParameterSpec(
        "image_transport",
        "raw",
        "raw: sensor_msgs/Image on the image topics; compressed: sensor_msgs/CompressedImage "
        "on <image topic>/compressed",
        choices=("raw", "compressed"),
    ),
    ParameterSpec(
        "image_reliability",
        "best_effort",
        "image subscription reliability; best_effort accepts reliable and best-effort "
        "publishers, reliable accepts only reliable ones",
        choices=("best_effort", "reliable"),
    ),
    ParameterSpec("image_queue_depth", 5, "image subscription depth, messages", low=1, high=100),
    ParameterSpec(
        "left_tilt_topic",
        "/camera/left/tilt",
        "left tilt sensor readings, radians (message type: tilt_type)",
    ),
    ParameterSpec("right_tilt_topic", "/camera/right/tilt", "right tilt sensor, as the left"),
    ParameterSpec(
        "tilt_type",
        "vector3_stamped",
        "tilt message: vector3_stamped (vector.x) or joint_state (sensor_msgs/JointState "
        "position[0]), radians",
        choices=("vector3_stamped", "joint_state"),
    ),
    ParameterSpec(
        "use_camera_info",
        True,
        "subscribe to CameraInfo and range with each box's bearing (else tilts alone)",
    ),
    ParameterSpec(
        "left_camera_info_topic", "/camera/left/camera_info", "left sensor_msgs/CameraInfo"
    ),
    ParameterSpec(
        "right_camera_info_topic", "/camera/right/camera_info", "right sensor_msgs/CameraInfo"
    ),
    # Outputs
    ParameterSpec(
        "left_detections_topic", "~/left/detections", "left detections, MarkerArray (README)"
    ),
    ParameterSpec("right_detections_topic", "~/right/detections", "right detections, MarkerArray"),
    ParameterSpec(
        "matched_objects_topic", "~/matched_objects", "matched, ranged objects, MarkerArray"
    ),
    ParameterSpec("debug_image_topic", "~/debug_image", "annotated sensor_msgs/Image, rgb8"),
    ParameterSpec("diagnostics_topic", "/diagnostics", "diagnostic_msgs/DiagnosticArray"),
    ParameterSpec("publish_detections", True, "publish the per-camera detections"),
    ParameterSpec("publish_matched_objects", True, "publish the matched objects"),
    ParameterSpec("publish_debug_image", False, "publish the annotated debug image"),
    ParameterSpec("rig_frame_id", "stereo_rig", "frame_id of the matched objects (rig frame)"),
    # Rig and pipeline (PipelineConfig)
    ParameterSpec(
        "baseline_m", _settings_default("baseline_m"), "camera baseline, metres", True, low=0.0
    ),
    ParameterSpec(
        "left_tilt_rad",
        float("nan"),
        "left tilt used when no fresh reading, radians (NaN: none, no range)",
        True,
    ),
    ParameterSpec("right_tilt_rad", float("nan"), "right tilt fallback, radians", True),
    ParameterSpec(
        "tilt_max_age_s",
        0.25,
        "a tilt reading further than this from its image's stamp is stale, seconds",
        True,
        low=0.0,
    ),
    ParameterSpec(
        "score_threshold",
        _settings_default("score_threshold"),
        "detections below this score are dropped",
        True,
        low=0.0,
        high=1.0,
    ),
    ParameterSpec(
        "iou_threshold",
        _settings_default("iou_threshold"),
        "least IoU of a left/right match",
        True,
        low=0.0,
        high=1.0,
    ),
    ParameterSpec(
        "matcher",
        _settings_default("matcher"),
        "iou (thesis) or epipolar (needs CameraInfo)",
        True,
        choices=("iou", "epipolar"),
    ),
    ParameterSpec(
        "min_range_m", _settings_default("min_range_m"), "epipolar search, metres", True, low=0.0
    ),
    ParameterSpec(
        "max_range_m", _settings_default("max_range_m"), "epipolar search, metres", True, low=0.0
    ),
    ParameterSpec(
        "angle_sigma_rad",
        _settings_default("angle_sigma_rad"),
        "tilt sensor standard deviation, radians",
        True,
        low=0.0,
    ),
    ParameterSpec(
        "centre_sigma_px",
        _settings_default("centre_sigma_px"),
        "box centre standard deviation, pixels",
        True,
        low=0.0,
    ),
    ParameterSpec(
        "min_convergence_rad",
        _settings_default("min_convergence_rad"),
        "rays converging by less are not ranged, radians",
        True,
        low=0.0,
    ),
    # Pairing, rate and health
    ParameterSpec(
        "sync_slop_s", 0.02, "largest left/right stamp difference of a pair, seconds", True, low=0.0
    ),
    ParameterSpec("sync_queue_size", 10, "unpaired frames kept per camera", low=1, high=1000),
    ParameterSpec(
        "max_rate_hz",
        15.0,
        "pairs processed per second at most (0: no limit); extra pairs are dropped, counted",
        True,
        low=0.0,
    ),
    ParameterSpec(
        "camera_timeout_s",
        1.0,
        "a camera silent longer is reported WARN and the other runs alone, seconds",
        True,
        low=0.0,
    ),
    ParameterSpec("diagnostics_period_s", 1.0, "seconds between diagnostics", low=0.01),
    ParameterSpec("warn_period_s", 5.0, "least seconds between two warnings of a kind", low=0.0),
    # Model
    ParameterSpec("model_path", "", "DragNet checkpoint; empty: the bundled model"),
    ParameterSpec(
        "backend",
        _settings_default("backend"),
        "inference backend; auto: the fastest measured at activation (see diagnostics)",
        choices=BACKENDS,
    ),
    ParameterSpec("device", _settings_default("device"), "eager backend device", choices=DEVICES),
    ParameterSpec(
        "input_size", 0, "network input side, pixels (0: the checkpoint's)", low=0, high=4096
    ),
    ParameterSpec(
        "score_calibration",
        "",
        "per-class score calibration: empty (raw scores), card (the model card's: its "
        "calibrated safety point is a score_threshold on these scores) or a JSON file",
    ),
    ParameterSpec(
        "num_threads",
        _settings_default("num_threads"),
        "torch / OpenCV CPU threads (0: all cores but one, kept for DDS and decoding)",
        low=0,
    ),
)

_BY_NAME = {p.name: p for p in PARAMETERS}
SETTINGS_FIELDS = FIELDS
"""Parameters that are :class:`PipelineConfig` fields: a change builds a new config."""


def spec(name: str) -> ParameterSpec:
    """The spec of parameter ``name`` (KeyError if there is none)."""
    return _BY_NAME[name]


def check_value(name: str, value: Any) -> str:
    """Why ``value`` is not allowed for ``name``; ``""`` when it is."""
    p = _BY_NAME[name]
    if p.choices and value not in p.choices:
        return f"{name} must be one of {', '.join(p.choices)}, got {value!r}"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if p.low is not None and not value >= p.low:
            return f"{name} must be >= {p.low}, got {value!r}"
        if p.high is not None and not value <= p.high:
            return f"{name} must be <= {p.high}, got {value!r}"
    return ""


def pipeline_config(values: dict[str, Any]) -> PipelineConfig:
    """The :class:`PipelineConfig` of parameter ``values`` (ConfigError, a ValueError, when
    inconsistent)."""
    return PipelineConfig(**{name: values[name] for name in SETTINGS_FIELDS})


def _format_default(value: Any) -> str:
    if isinstance(value, float):  # always with a point: -p name:=10 would be an integer
        text = "nan" if math.isnan(value) else f"{value:.6g}"
        return text if any(c in text for c in ".en") else text + ".0"
    if value == "":
        return '""'
    return str(value).lower() if isinstance(value, bool) else str(value)


def parameters_help() -> str:
    """One line per parameter: ``name (type, default) description``, ``*`` = runtime."""
    lines = ["parameters (* = may change at runtime):"]
    for p in PARAMETERS:
        mark = "*" if p.runtime else " "
        kind = type(p.default).__name__
        choices = f" [{' | '.join(p.choices)}]" if p.choices else ""
        lines.append(
            f" {mark} {p.name} ({kind}, {_format_default(p.default)}): {p.description}{choices}"
        )
    return "\n".join(lines)
