"""Pinhole camera model: ray angles from box centres, checked by projecting known 3-D points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dragline_perception.ranging.camera import (
    PinholeIntrinsics,
    StereoGeometry,
    left_ray_angle,
    right_ray_angle,
)
from dragline_perception.ranging.errors import RangingError
from dragline_perception.ranging.triangulation import triangulate

K = [900.0, 0.0, 639.5, 0.0, 905.0, 359.5, 0.0, 0.0, 1.0]


def rig(tilt1_deg: float = 80.0, tilt2_deg: float = 84.0, baseline: float = 10.0) -> StereoGeometry:
    left = PinholeIntrinsics.from_camera_info_k(K, 1280, 720)
    right = PinholeIntrinsics(fx=1100.0, fy=1090.0, cx=960.0, cy=540.0, width=1920, height=1080)
    return StereoGeometry(baseline, left, right, math.radians(tilt1_deg), math.radians(tilt2_deg))


def test_from_camera_info_k_reads_row_major() -> None:
    # Reference: the CameraInfo k layout [fx, 0, cx, 0, fy, cy, 0, 0, 1] by hand.
    camera = PinholeIntrinsics.from_camera_info_k(K, 1280, 720)
    assert (camera.fx, camera.fy, camera.cx, camera.cy) == (900.0, 905.0, 639.5, 359.5)
    assert (camera.width, camera.height) == (1280, 720)


@pytest.mark.parametrize(
    ("k", "words"),
    [
        ([0.0] * 9, "not calibrated"),
        ([900.0, 0.0, 640.0, 0.0, -900.0, 360.0, 0.0, 0.0, 1.0], "positive"),
        ([900.0, 0.0, 640.0, 0.0, math.nan, 360.0, 0.0, 0.0, 1.0], "non-finite"),
        ([900.0, 2.0, 640.0, 0.0, 900.0, 360.0, 0.0, 0.0, 1.0], "skew"),
        ([900.0, 0.0, 640.0, 0.0, 900.0, 360.0, 0.0, 0.0, 2.0], "not an intrinsic"),
        ([900.0, 0.0, 640.0], "9 values"),
    ],
)
def test_bad_camera_info_rejected(k: list[float], words: str) -> None:
    # Reference: hand-made invalid matrices.
    with pytest.raises(RangingError, match=words):
        PinholeIntrinsics.from_camera_info_k(k, 1280, 720)


def test_bearing_sign_and_value() -> None:
    # Reference: atan of the pixel offset over the focal length, by hand.
    camera = PinholeIntrinsics.from_camera_info_k(K, 1280, 720)
    assert camera.horizontal_bearing(639.5) == 0.0
    assert camera.horizontal_bearing(639.5 + 900.0) == pytest.approx(math.pi / 4, abs=1e-15)
    assert camera.horizontal_bearing(639.5 - 900.0) == pytest.approx(-math.pi / 4, abs=1e-15)
    # Normalized x = (u + 0.5) / width: the image centre 0.5 is pixel 639.5.
    assert camera.horizontal_bearing_normalized(0.5) == 0.0
    assert left_ray_angle(1.4, 0.1) == pytest.approx(1.3)
    assert right_ray_angle(1.4, 0.1) == pytest.approx(1.5)


def test_rotations_are_proper_and_axes_as_documented() -> None:
    # Reference: the optical axis of each camera at its tilt from the baseline, by hand.
    geometry = rig()
    for rotation in (geometry.left_rotation(), geometry.right_rotation()):
        np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(rotation) == pytest.approx(1.0)
    t1, t2 = geometry.left_tilt_rad, geometry.right_tilt_rad
    np.testing.assert_allclose(geometry.left_rotation()[2], [math.cos(t1), math.sin(t1), 0.0])
    np.testing.assert_allclose(geometry.right_rotation()[2], [-math.cos(t2), math.sin(t2), 0.0])
    # A point on each optical axis projects onto the principal point.
    on_left_axis = geometry.left_centre() + 50.0 * geometry.left_rotation()[2]
    np.testing.assert_allclose(geometry.project_left(on_left_axis)[0], [639.5, 359.5], atol=1e-9)


POINTS_WORLD = [
    (0.0, 60.0, 0.0),  # centred, in the triangulation plane
    (-14.0, 35.0, 4.0),  # beyond the left camera, above the plane
    (22.0, 90.0, -6.0),  # beyond the right camera, below the plane
    (3.0, 400.0, 10.0),  # far, near-parallel rays
    (-2.0, 18.0, 1.0),  # close
]


@pytest.mark.parametrize("point", POINTS_WORLD)
def test_projected_point_triangulates_back_exactly(point: tuple[float, float, float]) -> None:
    # Reference: a known world point projected into both pinhole cameras; its in-plane range.
    geometry = rig()
    world = np.array(point)
    ((u1, _),) = geometry.project_left(world)
    ((u2, _),) = geometry.project_right(world)
    theta1, theta2 = geometry.ray_angles(u1, u2)
    result = triangulate(theta1, theta2, geometry.baseline_m)
    in_plane = math.hypot(point[0], point[1])
    assert result.range_m == pytest.approx(in_plane, rel=1e-9)
    assert result.perpendicular_distance_m == pytest.approx(point[1], rel=1e-9)
    assert result.offset_m == pytest.approx(point[0], abs=1e-9 * in_plane)
    # The same through normalized box-centre coordinates.
    x1, _ = geometry.left.pixel_to_normalized(u1, 0.0)
    x2, _ = geometry.right.pixel_to_normalized(u2, 0.0)
    assert geometry.ray_angles_normalized(x1, x2) == pytest.approx((theta1, theta2), abs=1e-13)


def test_off_centre_object_needs_the_bearing() -> None:
    # Reference: the thesis's tilt-only angles mis-range an off-centre object; bearings fix it.
    geometry = rig()
    world = np.array([15.0, 50.0, 0.0])
    ((u1, _),) = geometry.project_left(world)
    ((u2, _),) = geometry.project_right(world)
    tilt_only = triangulate(geometry.left_tilt_rad, geometry.right_tilt_rad, geometry.baseline_m)
    with_bearing = triangulate(*geometry.ray_angles(u1, u2), geometry.baseline_m)
    true_range = math.hypot(15.0, 50.0)
    assert abs(tilt_only.range_m - true_range) > 5.0
    assert with_bearing.range_m == pytest.approx(true_range, rel=1e-9)


def test_bad_geometry_rejected() -> None:
    # Reference: hand cases.
    camera = PinholeIntrinsics.from_camera_info_k(K, 1280, 720)
    with pytest.raises(RangingError, match="baseline"):
        StereoGeometry(0.0, camera, camera, 1.4, 1.4)
    with pytest.raises(RangingError, match="left_tilt_rad"):
        StereoGeometry(5.0, camera, camera, math.nan, 1.4)
    with pytest.raises(RangingError, match="image size"):
        PinholeIntrinsics(900.0, 900.0, 640.0, 360.0, 0, 720)
