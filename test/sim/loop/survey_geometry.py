"""Stereo surveys made from 3-D geometry: an independent reference for the stereo model.

:func:`geometric_survey` places two cameras and a set of objects in space, rotates each
camera by an explicit matrix, projects through a pinhole and lets the sensors misreport. It
uses neither :mod:`dragline_perception.ranging.rig_errors` nor anything else of
:mod:`dragline_perception.ranging` (only the conventions documented in
``dragline_perception/ranging/camera.py``: where the cameras are, what a tilt is, the pixel
convention), so a sign or convention error in the model's code path shows as a mismatch.
"""

from __future__ import annotations

import math

import numpy as np

from dragline_sim.loop.dataset import Column, MeasuredDataset

RIG = {"baseline_m": 30.0, "fx_px": 1116.0, "cx_px": 319.5}
WIDTH_PX = 640
CONDITIONS = (
    Column("left_u_px", "px", "box centre column, left image"),
    Column("right_u_px", "px", "box centre column, right image"),
    Column("left_tilt_rad", "rad", "left tilt sensor reading"),
    Column("right_tilt_rad", "rad", "right tilt sensor reading"),
    Column("lateral_speed_mps", "m/s", "object's speed along the baseline (+X)"),
    Column("time_s", "s", "time of the left exposure"),
)
DOWN = np.array([0.0, 0.0, -1.0])


def world_to_camera(yaw_rad: float) -> np.ndarray:
    """(3, 3) rotation, world -> an upright camera whose optical axis points at ``yaw_rad``
    from +X toward +Y; rows: the camera's x (right), y (down), z (forward) in the world."""
    forward = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    right = np.cross(DOWN, forward)  # right x down = forward: a right-handed camera frame
    return np.stack((right, DOWN, forward))


def project_column(point, centre, yaw_rad, fx_px, cx_px, k1):
    """The pixel column of a world point in a camera at ``centre`` with yaw ``yaw_rad``,
    principal point ``cx_px`` and radial term k1 (x_ideal = x_d (1 + k1 x_d^2))."""
    p = world_to_camera(yaw_rad) @ (np.asarray(point, float) - centre)
    if p[2] <= 0:
        raise ValueError(f"point {point} is behind the camera at {centre}")
    x_ideal = p[0] / p[2]
    x = x_ideal
    for _ in range(50):  # Newton on x (1 + k1 x^2) = x_ideal
        x -= (x * (1.0 + k1 * x * x) - x_ideal) / (1.0 + 3.0 * k1 * x * x)
    return cx_px + fx_px * x


def geometric_survey(
    seed: int = 0,
    rows: int = 200,
    *,
    tilt_bias_rad: float = 0.0,
    tilt_bias_difference_rad: float = 0.0,
    tilt_bias_drift_rad_per_s: float = 0.0,
    tilt_scale_error: float = 0.0,
    baseline_error_m: float = 0.0,
    radial_distortion_k1: float = 0.0,
    left_cx_offset_px: float = 0.0,
    right_cx_offset_px: float = 0.0,
    right_exposure_delay_s: float = 0.0,
    forward_offset_m: float = 0.0,
    pixel_noise_px: float = 0.3,
    tilt_noise_rad: float = 1e-4,
    survey_noise_m: float = 0.02,
    outlier_fraction: float = 0.0,
    duration_s: float = 600.0,
    range_m: tuple[float, float] = (40.0, 300.0),
    max_bearing_deg: float = 35.0,
    aim_error_deg: float = 6.0,
    max_height_m: float = 3.0,
    max_speed_mps: float = 4.0,
) -> tuple[MeasuredDataset, dict, np.ndarray]:
    """A ``stereo_ranging`` dataset of ``rows`` objects seen by a rig with the given errors.

    Geometry (world frame of ``camera.py``: X along the baseline toward the right camera, Y
    forward, Z up): the cameras sit at ``(-B/2, 0, 0)`` and ``(+B/2, 0, 0)`` with ``B =
    30 m + baseline_error_m``. Each object is at a horizontal distance in ``range_m`` and a
    bearing within ``+-max_bearing_deg`` from the survey point ``(0, -forward_offset_m, 0)``
    (the cameras sit that far ahead of it), ``+-max_height_m`` high. Each camera is yawed to
    point at the object, off it by up to ``aim_error_deg``; its true tilt is the interior
    angle of its optical axis (left: from +X, right: from -X). Columns come from
    :func:`project_column` with fx = 1116 px and the true principal point 319.5 px + the
    camera's offset, plus Gaussian ``pixel_noise_px``. The right image is exposed
    ``right_exposure_delay_s`` after the left, the object having moved along +X at its
    ``lateral_speed_mps`` (uniform in ``[0, max_speed_mps]``). The tilt sensors read
    ``(true - bias(t)) / (1 + tilt_scale_error)`` plus Gaussian ``tilt_noise_rad``, with
    left and right biases ``c(t) + d/2`` and ``c(t) - d/2``, ``c(t) = tilt_bias_rad +
    tilt_bias_drift_rad_per_s t``, ``d = tilt_bias_difference_rad``. The outcome is the
    object's horizontal distance from the survey point at the left exposure plus Gaussian
    ``survey_noise_m``; a fraction ``outlier_fraction`` of rows gets a gross error of
    +-20..60 m. Rows are in time order, ``time_s`` evenly over ``[0, duration_s]``.

    Returns ``(dataset, truth, outliers)``: ``truth`` holds every error above by name (the
    stereo model's parameter names), ``baseline_m`` (true), and per row ``range_m`` (the
    noise-free outcome), ``object_xyz`` (n, 3) at the left exposure and the true
    ``left_tilt_rad`` / ``right_tilt_rad``; ``outliers`` the sorted indices of the rows with
    a gross error.
    """
    rng = np.random.default_rng(seed)
    fx, cx = RIG["fx_px"], RIG["cx_px"]
    baseline = RIG["baseline_m"] + baseline_error_m
    left_centre = np.array([-0.5 * baseline, 0.0, 0.0])
    right_centre = np.array([0.5 * baseline, 0.0, 0.0])
    survey_point = np.array([0.0, -forward_offset_m, 0.0])

    time = np.linspace(0.0, duration_s, rows)
    distance = rng.uniform(*range_m, rows)
    direction = np.radians(rng.uniform(-max_bearing_deg, max_bearing_deg, rows))
    height = rng.uniform(-max_height_m, max_height_m, rows)
    objects = survey_point + np.stack(
        (distance * np.sin(direction), distance * np.cos(direction), height), axis=1
    )
    speed = rng.uniform(0.0, max_speed_mps, rows)
    aim = np.radians(aim_error_deg)
    aim_errors = rng.uniform(-aim, aim, (rows, 2))

    u = np.empty((rows, 2))
    tilts = np.empty((rows, 2))
    for i, point in enumerate(objects):
        moved = point + np.array([speed[i] * right_exposure_delay_s, 0.0, 0.0])
        yaw1 = math.atan2(point[1], point[0] - left_centre[0]) + aim_errors[i, 0]
        yaw2 = math.atan2(point[1], point[0] - right_centre[0]) + aim_errors[i, 1]
        tilts[i] = yaw1, math.pi - yaw2  # interior angles from +X (left) and -X (right)
        u[i, 0] = project_column(
            point, left_centre, yaw1, fx, cx + left_cx_offset_px, radial_distortion_k1
        )
        u[i, 1] = project_column(
            moved, right_centre, yaw2, fx, cx + right_cx_offset_px, radial_distortion_k1
        )
    if np.any((u < -0.5) | (u > WIDTH_PX - 0.5)):
        raise ValueError("an object falls outside a 640 px image: reduce aim_error_deg")
    u += rng.normal(0.0, pixel_noise_px, (rows, 2))

    common = tilt_bias_rad + tilt_bias_drift_rad_per_s * time
    bias = np.stack((common + 0.5 * tilt_bias_difference_rad,
                     common - 0.5 * tilt_bias_difference_rad), axis=1)  # fmt: skip
    readings = (tilts - bias) / (1.0 + tilt_scale_error)
    readings += rng.normal(0.0, tilt_noise_rad, (rows, 2))

    true_range = np.hypot(*(objects[:, :2] - survey_point[:2]).T)
    surveyed = true_range + rng.normal(0.0, survey_noise_m, rows)
    outliers = np.sort(rng.choice(rows, int(round(outlier_fraction * rows)), replace=False))
    gross = rng.uniform(20.0, 60.0, len(outliers)) * rng.choice((-1.0, 1.0), len(outliers))
    surveyed[outliers] += gross

    table = {
        "left_u_px": u[:, 0],
        "right_u_px": u[:, 1],
        "left_tilt_rad": readings[:, 0],
        "right_tilt_rad": readings[:, 1],
        "lateral_speed_mps": speed,
        "time_s": time,
        "range_m": surveyed,
    }
    dataset = MeasuredDataset(
        name="geometric_survey",
        description="stereo survey made from 3-D geometry with known rig errors",
        model="stereo_ranging",
        model_config=dict(RIG),
        conditions=CONDITIONS,
        outcome=Column("range_m", "m", "horizontal distance from the survey point"),
        metric="rmse",
        table=table,
        order="time_s",
    )
    truth = {
        "tilt_bias_rad": tilt_bias_rad,
        "tilt_bias_difference_rad": tilt_bias_difference_rad,
        "tilt_bias_drift_rad_per_s": tilt_bias_drift_rad_per_s,
        "tilt_scale_error": tilt_scale_error,
        "baseline_error_m": baseline_error_m,
        "radial_distortion_k1": radial_distortion_k1,
        "left_cx_offset_px": left_cx_offset_px,
        "right_cx_offset_px": right_cx_offset_px,
        "right_exposure_delay_s": right_exposure_delay_s,
        "forward_offset_m": forward_offset_m,
        "baseline_m": baseline,
        "range_m": true_range,
        "object_xyz": objects,
        "left_tilt_rad": tilts[:, 0],
        "right_tilt_rad": tilts[:, 1],
    }
    return dataset, truth, outliers
