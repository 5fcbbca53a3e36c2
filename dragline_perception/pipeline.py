"""The stereo pipeline: detect both views in one batch, match them, range each match.

One :class:`StereoPipeline`, made by :func:`build_pipeline` from a
:class:`~dragline_perception.config.PipelineConfig`, is what the ``detector`` node, bag replay,
the demo and the accuracy tools run, so live and offline results come from the same code. It
is ROS-free: inputs are RGB arrays, tilt angles in radians and optional intrinsics; outputs
are plain dataclasses that the shells turn into messages. A pipeline never changes: for other
settings :meth:`StereoPipeline.reconfigured` returns a new one (sharing the loaded network
when the model fields are the same).

Per pair (thesis 4.4.6, Figures 4.9-4.10):

1. Both images go through the detector as one batch; its post-processing drops detections
   below ``score_threshold``.
2. Left and right detections are matched one-to-one: same class and IoU of their normalized
   boxes at least ``iou_threshold`` (``matcher = "iou"``), or IoU after removing the disparity
   the geometry allows (``matcher = "epipolar"``, needs intrinsics).
3. Each match is triangulated (eq. 4.18). A ray's angle to the baseline is the camera's tilt,
   plus the bearing of the box centre from the principal point when intrinsics are known.
   The range uncertainty propagates ``angle_sigma_rad`` (tilt sensor) and, with intrinsics,
   ``centre_sigma_px`` (box centre noise) through the triangulation.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from dragline_perception.config import MATCHERS, PipelineConfig
from dragline_perception.core.detections import ImageDetections
from dragline_perception.ranging.camera import PinholeIntrinsics, StereoGeometry
from dragline_perception.ranging.matching import Match, match_by_iou, match_epipolar
from dragline_perception.ranging.triangulation import RangeResult, try_triangulate

__all__ = [
    "MATCHERS",
    "DetectsImages",
    "PipelineConfig",
    "RangedObject",
    "StereoFrame",
    "StereoPipeline",
    "StereoResult",
    "build_pipeline",
]


class DetectsImages(Protocol):
    """What the pipeline needs of a detector: its label map and batched detection.

    A detector that also has ``with_score_threshold(t)`` (the real one) is given the
    config's threshold for its post-processing; one without it (a test's stand-in) is used
    as it is.
    """

    class_names: Sequence[str]

    def detect(self, images: list[np.ndarray]) -> list[ImageDetections]: ...


@dataclass(frozen=True)
class StereoFrame:
    """One synchronised pair: RGB uint8 images, tilt angles (radians), optional intrinsics.

    ``left_tilt_rad`` / ``right_tilt_rad`` are each camera's optical-axis angle to the
    baseline (thesis theta_1, theta_2); NaN when the sensor reading is missing or bad.
    """

    left_image: np.ndarray
    right_image: np.ndarray
    left_tilt_rad: float
    right_tilt_rad: float
    stamp_ns: int = 0
    left_intrinsics: PinholeIntrinsics | None = None
    right_intrinsics: PinholeIntrinsics | None = None


@dataclass(frozen=True)
class RangedObject:
    """A matched object: indices into the two cameras' detections, IoU, its range."""

    class_id: int
    left_index: int
    right_index: int
    iou: float
    range: RangeResult


@dataclass
class StereoResult:
    """Everything one pair produced. Boxes of ``left``/``right`` are in pixels."""

    stamp_ns: int
    left: ImageDetections
    right: ImageDetections
    left_size: tuple[int, int]  # (width, height) pixels
    right_size: tuple[int, int]
    objects: list[RangedObject]
    rejected: Counter = field(default_factory=Counter)  # reason code -> count this pair
    seconds: float = 0.0

    def normalized(self, side: str) -> np.ndarray:
        """``(N, 4)`` boxes of one side divided by that image's width and height."""
        detections, (width, height) = (
            (self.left, self.left_size) if side == "left" else (self.right, self.right_size)
        )
        return detections.boxes / np.array([width, height, width, height], dtype=np.float64)


class StereoPipeline:
    """Detect, match and range; see the module docstring.

    Args:
        detector: see :class:`DetectsImages`; the network is not loaded here.
        config: thresholds, matcher and rig (its model fields are what ``detector`` was
            loaded from, when :func:`build_pipeline` made it).
    """

    def __init__(self, detector: DetectsImages, config: PipelineConfig | None = None) -> None:
        self.config = config or PipelineConfig()
        with_threshold = getattr(detector, "with_score_threshold", None)
        self.detector = (
            with_threshold(self.config.score_threshold) if with_threshold else detector
        )

    def reconfigured(self, config: PipelineConfig) -> StereoPipeline:
        """A pipeline for ``config``: the same loaded network when only thresholds, matcher
        or rig differ (cheap), else :func:`build_pipeline` (loads the model)."""
        if config.same_model(self.config):
            return StereoPipeline(self.detector, config)
        return build_pipeline(config)

    @property
    def class_names(self) -> tuple[str, ...]:
        return tuple(self.detector.class_names)

    def detect(self, images: list[np.ndarray]) -> list[ImageDetections]:
        """Detections of every image, one batch (post-processing applied the threshold)."""
        return list(self.detector.detect(images))

    def process(self, frame: StereoFrame) -> StereoResult:
        start = time.perf_counter()
        left, right = self.detect([frame.left_image, frame.right_image])
        result = StereoResult(
            frame.stamp_ns,
            left,
            right,
            (frame.left_image.shape[1], frame.left_image.shape[0]),
            (frame.right_image.shape[1], frame.right_image.shape[0]),
            [],
        )
        self.match_and_range(frame, result)
        result.seconds = time.perf_counter() - start
        return result

    def process_single(self, image: np.ndarray) -> ImageDetections:
        """One camera only (the other is silent): detections, no range."""
        return self.detect([image])[0]

    def _geometry(self, frame: StereoFrame) -> StereoGeometry | None:
        if frame.left_intrinsics is None or frame.right_intrinsics is None:
            return None
        return StereoGeometry(
            self.config.baseline_m,
            frame.left_intrinsics,
            frame.right_intrinsics,
            frame.left_tilt_rad,
            frame.right_tilt_rad,
        )

    def matches(self, frame: StereoFrame, result: StereoResult) -> list[Match]:
        s = self.config
        left_boxes, right_boxes = result.normalized("left"), result.normalized("right")
        if s.matcher == "epipolar":
            geometry = self._geometry(frame) if self._tilts_ok(frame) else None
            if geometry is not None:
                return match_epipolar(
                    left_boxes,
                    result.left.labels,
                    right_boxes,
                    result.right.labels,
                    geometry,
                    min_range_m=s.min_range_m,
                    max_range_m=s.max_range_m,
                    iou_threshold=s.iou_threshold,
                )
            result.rejected["epipolar_needs_intrinsics_and_tilts"] += 1
        return match_by_iou(
            left_boxes, result.left.labels, right_boxes, result.right.labels, s.iou_threshold
        )

    @staticmethod
    def _tilts_ok(frame: StereoFrame) -> bool:
        return math.isfinite(frame.left_tilt_rad) and math.isfinite(frame.right_tilt_rad)

    def match_and_range(self, frame: StereoFrame, result: StereoResult) -> None:
        s = self.config
        for match in self.matches(frame, result):
            theta1, theta2, sigma1, sigma2 = self._ray_angles(frame, result, match)
            ranged = try_triangulate(
                theta1,
                theta2,
                s.baseline_m,
                theta1_sigma_rad=sigma1,
                theta2_sigma_rad=sigma2,
                min_convergence_rad=s.min_convergence_rad,
            )
            if not ranged.valid:
                result.rejected[ranged.code] += 1
            result.objects.append(
                RangedObject(
                    int(result.left.labels[match.left_index]),
                    match.left_index,
                    match.right_index,
                    float(match.iou),
                    ranged,
                )
            )

    def _ray_angles(self, frame: StereoFrame, result: StereoResult, match: Match):
        s = self.config
        theta1, theta2 = frame.left_tilt_rad, frame.right_tilt_rad
        sigma1 = sigma2 = s.angle_sigma_rad
        if frame.left_intrinsics is not None and frame.right_intrinsics is not None:
            left_box = result.normalized("left")[match.left_index]
            right_box = result.normalized("right")[match.right_index]
            left_k, right_k = frame.left_intrinsics, frame.right_intrinsics
            bearing1 = left_k.horizontal_bearing_normalized(0.5 * (left_box[0] + left_box[2]))
            bearing2 = right_k.horizontal_bearing_normalized(0.5 * (right_box[0] + right_box[2]))
            theta1 = theta1 - bearing1
            theta2 = theta2 + bearing2
            sigma1 = math.hypot(sigma1, s.centre_sigma_px / left_k.fx)
            sigma2 = math.hypot(sigma2, s.centre_sigma_px / right_k.fx)
        return theta1, theta2, sigma1, sigma2


def build_pipeline(config: PipelineConfig, detector: DetectsImages | None = None) -> StereoPipeline:
    """The pipeline of ``config``: loads its detector
    (:func:`~dragline_perception.detection.detector.load_detector`) unless one is given.
    Imports torch only when it loads one, so importing this module stays light."""
    if detector is None:
        from dragline_perception.detection.detector import load_detector

        detector = load_detector(config)
    return StereoPipeline(detector, config)
