"""The stereo pipeline: detect both views in one batch, match them, range each match.

One :class:`StereoPipeline` object is what the ``detector`` node, bag replay and the tests
run, so live and offline results come from the same code. It is ROS-free: inputs are RGB
arrays, tilt angles in radians and optional intrinsics; outputs are plain dataclasses that
the shells turn into messages.

Per pair (thesis 4.4.6, Figures 4.9-4.10):

1. Both images go through the detector as one batch; detections below ``score_threshold``
   are dropped.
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
from dataclasses import dataclass, field

import numpy as np

from dragline_perception.data.annotations import ImageDetections
from dragline_perception.ranging.camera import PinholeIntrinsics, StereoGeometry
from dragline_perception.ranging.matching import Match, match_by_iou, match_epipolar
from dragline_perception.ranging.triangulation import RangeResult, try_triangulate

__all__ = ["RangedObject", "StereoFrame", "StereoPipeline", "StereoResult", "StereoSettings"]

MATCHERS = ("iou", "epipolar")


@dataclass(frozen=True)
class StereoSettings:
    """Thresholds and rig constants. Lengths in metres, angles in radians.

    Attributes:
        baseline_m: distance between the two cameras (thesis x).
        score_threshold: detections below this score are dropped.
        iou_threshold: least IoU of a left/right match.
        matcher: "iou" (the thesis's) or "epipolar".
        min_range_m, max_range_m: the ranges the epipolar matcher searches.
        angle_sigma_rad: one standard deviation of each tilt sensor reading.
        centre_sigma_px: one standard deviation of a box centre, pixels (with intrinsics).
        min_convergence_rad: rays converging by less than this are rejected.
    """

    baseline_m: float = 10.0
    score_threshold: float = 0.5
    iou_threshold: float = 0.5
    matcher: str = "iou"
    min_range_m: float = 5.0
    max_range_m: float = 2000.0
    angle_sigma_rad: float = math.radians(0.1)
    centre_sigma_px: float = 2.0
    min_convergence_rad: float = 1e-3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.baseline_m) and self.baseline_m > 0):
            raise ValueError(f"baseline_m must be a positive length, got {self.baseline_m}")
        if not 0 <= self.score_threshold <= 1:
            raise ValueError(f"score_threshold must be in [0, 1], got {self.score_threshold}")
        if not 0 < self.iou_threshold <= 1:
            raise ValueError(f"iou_threshold must be in (0, 1], got {self.iou_threshold}")
        if self.matcher not in MATCHERS:
            raise ValueError(f"matcher must be one of {MATCHERS}, got {self.matcher!r}")
        if not 0 < self.min_range_m < self.max_range_m:
            raise ValueError("need 0 < min_range_m < max_range_m")
        if self.angle_sigma_rad < 0 or self.centre_sigma_px < 0:
            raise ValueError("angle_sigma_rad and centre_sigma_px must be >= 0")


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
    """Detect, match and range; see the module docstring. ``detector`` has ``detect(images)``."""

    def __init__(self, detector, settings: StereoSettings | None = None) -> None:
        self.detector = detector
        self.settings = settings or StereoSettings()

    @property
    def class_names(self) -> tuple[str, ...]:
        return tuple(self.detector.class_names)

    def detect(self, images: list[np.ndarray]) -> list[ImageDetections]:
        """Detections above the score threshold, one batch for all images."""
        threshold = self.settings.score_threshold
        return [d.above(threshold) for d in self.detector.detect(images)]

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
            self.settings.baseline_m,
            frame.left_intrinsics,
            frame.right_intrinsics,
            frame.left_tilt_rad,
            frame.right_tilt_rad,
        )

    def matches(self, frame: StereoFrame, result: StereoResult) -> list[Match]:
        s = self.settings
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
        s = self.settings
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
        s = self.settings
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
