"""Errors of a stereo rig that a survey with known ranges can estimate.

The thesis's range (eq. 4.18) takes the tilt-sensor angles, the bearings of a box in each
image and the baseline as exact. Each effect below says how the truth differs from those
readings; :func:`ranges` evaluates eq. 4.18 (through :func:`triangulation.solve_law_of_sines`,
the code path of the live node) with them applied:

- tilt-sensor bias: true tilt = reading + bias, per camera (rad);
- tilt-sensor scale: true tilt = reading (1 + scale error), both sensors (-);
- baseline error: true baseline = nominal + error (m);
- lens distortion: one radial term, x_true = x_d (1 + k1 x_d^2) on the normalised column
  x_d = (u - cx) / fx, both lenses alike (-);
- camera mounting offset: both cameras sit ``forward_offset_m`` ahead of the line the
  survey ranges from, so the surveyed range is to a point that far behind them (m);
- principal-point offset, per camera: true cx = nominal cx + ``left_cx_offset_px`` (resp.
  ``right_cx_offset_px``); bearings (and the distortion) are taken about the true one (px);
- camera time offset: the right image is exposed ``right_exposure_delay_s`` after the left
  (negative: before it), while the object moves along the baseline (s). See below.

Camera time offset. A row's stamp is the left exposure, and the range it is surveyed with is
the object's at that instant. An object at ``(X, H)`` then, moving along +X (from camera 1
toward camera 2) at ``v`` (``lateral_speed_mps``, per row), is at ``(X + v dt, H)`` when the
right image is exposed ``dt`` later. The right camera at ``(x/2, 0)`` sees it along the same
direction (the same interior angle ``theta2``) as a camera at ``(x/2 - v dt, 0)`` would see
``(X, H)``: both rays meet at the object's position at the left exposure if the right camera
is taken to sit ``v dt`` further toward -X. So each row is triangulated over a baseline of
``x - v dt`` whose mid-point is ``(-v dt/2, 0)``: eq. 4.18 gives ``(X_e, H)`` about that
mid-point, and ``X = X_e - v dt/2`` about the rig's. A row whose ``x - v dt`` is not
positive gives NaN. Objects at rest (``v = 0``) are ranged with no error whatever ``dt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dragline_perception.ranging.camera import left_ray_angle, right_ray_angle
from dragline_perception.ranging.errors import RangingError
from dragline_perception.ranging.triangulation import solve_law_of_sines, validate_angles


@dataclass(frozen=True)
class RigErrors:
    """Departures of the rig from its nominal readings (all zero: the thesis's model)."""

    left_tilt_bias_rad: float = 0.0
    right_tilt_bias_rad: float = 0.0
    tilt_scale_error: float = 0.0
    baseline_error_m: float = 0.0
    radial_distortion_k1: float = 0.0
    forward_offset_m: float = 0.0
    left_cx_offset_px: float = 0.0
    right_cx_offset_px: float = 0.0
    right_exposure_delay_s: float = 0.0


def bearing(u_px: np.ndarray, fx_px: float, cx_px: float, k1: float = 0.0) -> np.ndarray:
    """Horizontal bearing (rad) of pixel columns, with radial distortion k1 removed."""
    x = (np.asarray(u_px, float) - cx_px) / fx_px
    return np.arctan(x * (1.0 + k1 * x * x))


def ranges(
    left_u_px: np.ndarray,
    right_u_px: np.ndarray,
    left_tilt_rad: np.ndarray,
    right_tilt_rad: np.ndarray,
    *,
    baseline_m: float,
    fx_px: float,
    cx_px: float,
    errors: RigErrors = RigErrors(),
    lateral_speed_mps: np.ndarray | None = None,
) -> np.ndarray:
    """Range (m) of each observation from the survey's reference point (the baseline's
    mid-point, moved back by the mounting offset); NaN where the corrected rays do not meet.

    ``lateral_speed_mps`` (n,): each object's speed along +X (from the left camera toward
    the right) at the left exposure; needed when ``errors.right_exposure_delay_s`` is not
    zero (see the module docstring), ignored when it is."""
    k1 = errors.radial_distortion_k1
    scale = 1.0 + errors.tilt_scale_error
    tilt1 = np.asarray(left_tilt_rad, float) * scale + errors.left_tilt_bias_rad
    tilt2 = np.asarray(right_tilt_rad, float) * scale + errors.right_tilt_bias_rad
    b1 = bearing(left_u_px, fx_px, cx_px + errors.left_cx_offset_px, k1)
    b2 = bearing(right_u_px, fx_px, cx_px + errors.right_cx_offset_px, k1)
    baseline = baseline_m + errors.baseline_error_m
    shift = _motion_during_delay(errors.right_exposure_delay_s, lateral_speed_mps, len(tilt1))
    out = np.full(len(tilt1), np.nan)
    for i in range(len(tilt1)):
        theta1 = left_ray_angle(float(tilt1[i]), float(b1[i]))
        theta2 = right_ray_angle(float(tilt2[i]), float(b2[i]))
        row_baseline = baseline - shift[i]
        try:
            validate_angles(theta1, theta2, row_baseline)
        except RangingError:
            continue
        offset, height = solve_law_of_sines(theta1, theta2, row_baseline)
        out[i] = math.hypot(offset - 0.5 * shift[i], height + errors.forward_offset_m)
    return out


def _motion_during_delay(delay_s: float, speed_mps: np.ndarray | None, count: int) -> np.ndarray:
    """``v dt`` (n,), metres: how far each object moves along +X between the exposures."""
    if delay_s == 0.0:
        return np.zeros(count)
    if speed_mps is None:
        raise RangingError(
            f"right_exposure_delay_s = {delay_s!r} s needs lateral_speed_mps (each object's "
            "speed along the baseline, m/s, e.g. from its track or per-image stamps): the "
            "delay's error is how far the object moves between the two exposures",
            "bad_parameter",
        )
    speed = np.asarray(speed_mps, float)
    if speed.shape != (count,):
        raise RangingError(
            f"lateral_speed_mps has shape {speed.shape}; need one speed per observation ({count},)",
            "bad_parameter",
        )
    return delay_s * speed


def _distort(x_true: np.ndarray, k1: float) -> np.ndarray:
    """The distorted normalised column x_d with x_d (1 + k1 x_d^2) = x_true (Newton)."""
    x = np.array(x_true, float)
    for _ in range(30):
        f = x * (1.0 + k1 * x * x) - x_true
        x -= f / (1.0 + 3.0 * k1 * x * x)
    return x


def synthetic_survey(
    count: int,
    *,
    baseline_m: float = 30.0,
    fx_px: float = 1116.0,
    cx_px: float = 319.5,
    errors: RigErrors = RigErrors(),
    range_m: tuple[float, float] = (40.0, 200.0),
    aim_error_rad: float = math.radians(4.0),
    pixel_noise_px: float = 0.3,
    tilt_noise_rad: float = math.radians(0.01),
    survey_noise_m: float = 0.05,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """A stereo sequence of ``count`` observations of objects at surveyed ranges, made with a
    rig that has ``errors`` (the readings are what its sensors report; the true geometry is
    what the survey measures). Columns: time_s, left_u_px, right_u_px, left_tilt_rad,
    right_tilt_rad, range_m. Both cameras track the object, each aimed off it by up to
    ``aim_error_rad``. The objects are at rest, so ``errors.right_exposure_delay_s`` has no
    effect on them."""
    rng = np.random.default_rng(seed)
    baseline = baseline_m + errors.baseline_error_m
    distance = rng.uniform(*range_m, count)  # from the survey reference point
    heading = rng.uniform(-0.25, 0.25, count)  # rad from straight ahead
    x_obj = distance * np.sin(heading)
    h_obj = distance * np.cos(heading) - errors.forward_offset_m  # ahead of the camera line
    theta1 = np.arctan2(h_obj, x_obj + 0.5 * baseline)
    theta2 = np.arctan2(h_obj, 0.5 * baseline - x_obj)
    tilt1 = theta1 + rng.uniform(-aim_error_rad, aim_error_rad, count)
    tilt2 = theta2 + rng.uniform(-aim_error_rad, aim_error_rad, count)
    bearing1, bearing2 = tilt1 - theta1, theta2 - tilt2  # theta1 = t1 - b1, theta2 = t2 + b2
    k1 = errors.radial_distortion_k1
    cx1, cx2 = cx_px + errors.left_cx_offset_px, cx_px + errors.right_cx_offset_px
    u1 = cx1 + fx_px * _distort(np.tan(bearing1), k1) + rng.normal(0, pixel_noise_px, count)
    u2 = cx2 + fx_px * _distort(np.tan(bearing2), k1) + rng.normal(0, pixel_noise_px, count)
    scale = 1.0 + errors.tilt_scale_error
    read1 = (tilt1 - errors.left_tilt_bias_rad) / scale + rng.normal(0, tilt_noise_rad, count)
    read2 = (tilt2 - errors.right_tilt_bias_rad) / scale + rng.normal(0, tilt_noise_rad, count)
    return {
        "time_s": np.arange(count, dtype=float),
        "left_u_px": u1,
        "right_u_px": u2,
        "left_tilt_rad": read1,
        "right_tilt_rad": read2,
        "range_m": distance + rng.normal(0, survey_noise_m, count),
    }
