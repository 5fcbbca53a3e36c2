"""Pinhole cameras of the stereo rig: each detection's own ray angle (beyond the thesis).

The thesis (4.4.6) takes the tilt sensor's angle as the ray angle, i.e. it assumes the object
sits at the image centre. With known intrinsics (sensor_msgs/CameraInfo ``k``) a detection's
ray angle is the tilt combined with the horizontal bearing of its box centre.

Conventions:

* World frame: origin at the baseline mid-point, X along the baseline toward camera 2 (right),
  Y forward (the thesis's H direction), Z up. Camera 1 (left) is at ``(-x/2, 0, 0)``, camera 2
  (right) at ``(+x/2, 0, 0)``. Triangulation (:mod:`.triangulation`) happens in the X-Y plane.
* Cameras are upright (image y axis along -Z), not pitched or rolled, with the image x axis in
  the X-Y plane, looking forward (+Y side). Each camera is rotated about the vertical axis by
  its *tilt*: the angle between the baseline and its optical axis, measured on its own side
  (for camera 1 from the direction toward camera 2, for camera 2 from the direction toward
  camera 1), so both tilts are interior angles like ``theta1, theta2``.
* Camera frame (ROS optical frame): x right in the image, y down, z along the optical axis.
  Camera 1's axes in the world: forward ``(cos t1, sin t1, 0)``, right ``(sin t1, -cos t1, 0)``;
  camera 2's: forward ``(-cos t2, sin t2, 0)``, right ``(sin t2, cos t2, 0)``; down ``(0, 0, -1)``.
* Bearing ``b = atan((u - cx) / fx)``, radians, positive right of the principal point. A point
  right of centre in the left image is nearer the baseline direction toward camera 2, so
  ``theta1 = tilt1 - b1``; in the right image it is farther from the direction toward camera 1,
  so ``theta2 = tilt2 + b2``. The bearing is that of the ray's projection on the X-Y plane, so
  points above or below the plane triangulate to their foot in the plane.
* Pixels: ``K`` uses the OpenCV/ROS convention that pixel column ``j`` has its centre at
  ``u = j``. Normalized boxes (``Detection.msg``) use ``x = column / width`` with pixel ``j``
  covering ``[j, j + 1)`` (as ``data/annotations.py``), so ``u = x * width - 0.5``.
  Lens distortion is not modelled: give boxes from rectified images (or accept its error).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dragline_perception.ranging.errors import RangingError

__all__ = [
    "PIXEL_CENTRE_OFFSET",
    "PinholeIntrinsics",
    "StereoGeometry",
    "left_ray_angle",
    "right_ray_angle",
]

PIXEL_CENTRE_OFFSET = 0.5
"""``u_K = x_normalized * width - PIXEL_CENTRE_OFFSET`` (see the module docstring)."""


@dataclass(frozen=True)
class PinholeIntrinsics:
    """A pinhole camera's intrinsics in pixels (CameraInfo ``k``), without skew or distortion.

    Attributes:
        fx, fy: focal lengths, pixels (> 0).
        cx, cy: principal point, pixels (OpenCV convention, pixel centres at integers).
        width, height: image size, pixels (> 0).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise RangingError(f"intrinsics {name} = {value!r} is not finite", "bad_intrinsics")
        if self.fx <= 0.0 or self.fy <= 0.0:
            raise RangingError(
                f"focal lengths must be positive, got fx={self.fx!r}, fy={self.fy!r} pixels; an "
                "all-zero CameraInfo k means the camera is not calibrated",
                "bad_intrinsics",
            )
        if self.width <= 0 or self.height <= 0:
            raise RangingError(
                f"image size must be positive, got {self.width!r} x {self.height!r} pixels",
                "bad_intrinsics",
            )

    @classmethod
    def from_camera_info_k(cls, k: Sequence[float], width: int, height: int) -> PinholeIntrinsics:
        """From sensor_msgs/CameraInfo ``k``: row-major 3x3 ``[fx, s, cx, 0, fy, cy, 0, 0, 1]``.

        Raises :class:`RangingError` for a ``k`` that is not 9 finite numbers, has a non-zero
        skew ``s`` or a last row other than ``(0, 0, 1)``.
        """
        values = [float(v) for v in k]
        if len(values) != 9:
            raise RangingError(
                f"CameraInfo k must have 9 values, got {len(values)}", "bad_intrinsics"
            )
        if not all(math.isfinite(v) for v in values):
            raise RangingError(f"CameraInfo k has a non-finite value: {values}", "bad_intrinsics")
        if not any(values):
            raise RangingError(
                "CameraInfo k is all zeros: the camera is not calibrated (calibrate it, or range "
                "with the tilt angles alone)",
                "bad_intrinsics",
            )
        fx, skew, cx, zero_a, fy, cy, zero_b, zero_c, one = values
        if skew != 0.0:
            raise RangingError(
                f"CameraInfo k has skew k[1] = {skew!r}; this model has none (recalibrate with "
                "zero skew)",
                "bad_intrinsics",
            )
        if (zero_a, zero_b, zero_c, one) != (0.0, 0.0, 0.0, 1.0):
            raise RangingError(
                f"CameraInfo k is not an intrinsic matrix (k[3], k[6], k[7], k[8] = "
                f"{zero_a}, {zero_b}, {zero_c}, {one}; expected 0, 0, 0, 1)",
                "bad_intrinsics",
            )
        return cls(fx=fx, fy=fy, cx=cx, cy=cy, width=int(width), height=int(height))

    def horizontal_bearing(self, u_px: float) -> float:
        """``atan((u - cx) / fx)``, radians, positive right of the principal point."""
        return math.atan((u_px - self.cx) / self.fx)

    def normalized_to_pixel(self, x_norm: float, y_norm: float) -> tuple[float, float]:
        """Normalized image coordinates (``Detection.msg``) to ``K`` pixel coordinates."""
        return (
            x_norm * self.width - PIXEL_CENTRE_OFFSET,
            y_norm * self.height - PIXEL_CENTRE_OFFSET,
        )

    def pixel_to_normalized(self, u_px: float, v_px: float) -> tuple[float, float]:
        """``K`` pixel coordinates to normalized image coordinates."""
        return (
            (u_px + PIXEL_CENTRE_OFFSET) / self.width,
            (v_px + PIXEL_CENTRE_OFFSET) / self.height,
        )

    def horizontal_bearing_normalized(self, x_norm: float) -> float:
        """Bearing of a normalized x (e.g. a box centre), radians."""
        return self.horizontal_bearing(x_norm * self.width - PIXEL_CENTRE_OFFSET)

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """``(N, 3)`` camera-frame points (x right, y down, z forward, z > 0) -> ``(N, 2)`` px."""
        points = np.asarray(points_camera, dtype=np.float64).reshape(-1, 3)
        u = self.cx + self.fx * points[:, 0] / points[:, 2]
        v = self.cy + self.fy * points[:, 1] / points[:, 2]
        return np.stack((u, v), axis=1)


def left_ray_angle(tilt_rad: float, bearing_rad: float = 0.0) -> float:
    """``theta1 = tilt1 - bearing1``: camera 1's ray angle from the baseline, radians."""
    return tilt_rad - bearing_rad


def right_ray_angle(tilt_rad: float, bearing_rad: float = 0.0) -> float:
    """``theta2 = tilt2 + bearing2``: camera 2's ray angle from the baseline, radians."""
    return tilt_rad + bearing_rad


@dataclass(frozen=True)
class StereoGeometry:
    """The rig at one instant: baseline (metres), both intrinsics and both tilts (radians)."""

    baseline_m: float
    left: PinholeIntrinsics
    right: PinholeIntrinsics
    left_tilt_rad: float
    right_tilt_rad: float

    def __post_init__(self) -> None:
        if not math.isfinite(self.baseline_m) or self.baseline_m <= 0.0:
            raise RangingError(f"baseline {self.baseline_m!r} m must be positive", "bad_baseline")
        for name in ("left_tilt_rad", "right_tilt_rad"):
            tilt = getattr(self, name)
            if not math.isfinite(tilt) or not 0.0 < tilt < math.pi:
                raise RangingError(f"{name} = {tilt!r} must be in (0, pi) radians", "bad_parameter")

    def left_centre(self) -> np.ndarray:
        """Camera 1's optical centre in the world frame, ``(3,)`` metres."""
        return np.array([-0.5 * self.baseline_m, 0.0, 0.0])

    def right_centre(self) -> np.ndarray:
        """Camera 2's optical centre in the world frame, ``(3,)`` metres."""
        return np.array([0.5 * self.baseline_m, 0.0, 0.0])

    def left_rotation(self) -> np.ndarray:
        """``(3, 3)`` world -> camera 1 rotation; rows are its right, down, forward axes."""
        c, s = math.cos(self.left_tilt_rad), math.sin(self.left_tilt_rad)
        return np.array([[s, -c, 0.0], [0.0, 0.0, -1.0], [c, s, 0.0]])

    def right_rotation(self) -> np.ndarray:
        """``(3, 3)`` world -> camera 2 rotation; rows are its right, down, forward axes."""
        c, s = math.cos(self.right_tilt_rad), math.sin(self.right_tilt_rad)
        return np.array([[s, c, 0.0], [0.0, 0.0, -1.0], [-c, s, 0.0]])

    def to_left_camera(self, points_world: np.ndarray) -> np.ndarray:
        """``(N, 3)`` world points -> camera 1 frame, metres."""
        points = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        return (points - self.left_centre()) @ self.left_rotation().T

    def to_right_camera(self, points_world: np.ndarray) -> np.ndarray:
        """``(N, 3)`` world points -> camera 2 frame, metres."""
        points = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        return (points - self.right_centre()) @ self.right_rotation().T

    def project_left(self, points_world: np.ndarray) -> np.ndarray:
        """``(N, 3)`` world points -> ``(N, 2)`` camera 1 pixels (points must be in front)."""
        return self.left.project(self.to_left_camera(points_world))

    def project_right(self, points_world: np.ndarray) -> np.ndarray:
        """``(N, 3)`` world points -> ``(N, 2)`` camera 2 pixels (points must be in front)."""
        return self.right.project(self.to_right_camera(points_world))

    def ray_angles(self, left_u_px: float, right_u_px: float) -> tuple[float, float]:
        """``(theta1, theta2)`` radians for an object at pixel columns ``left_u_px, right_u_px``."""
        return (
            left_ray_angle(self.left_tilt_rad, self.left.horizontal_bearing(left_u_px)),
            right_ray_angle(self.right_tilt_rad, self.right.horizontal_bearing(right_u_px)),
        )

    def ray_angles_normalized(self, left_x: float, right_x: float) -> tuple[float, float]:
        """``(theta1, theta2)`` radians for normalized x (e.g. box centres) in each image."""
        return (
            left_ray_angle(self.left_tilt_rad, self.left.horizontal_bearing_normalized(left_x)),
            right_ray_angle(self.right_tilt_rad, self.right.horizontal_bearing_normalized(right_x)),
        )
