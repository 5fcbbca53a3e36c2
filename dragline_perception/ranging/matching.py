"""Left/right view matching: which detections in the two images are the same object.

Thesis 4.4.6: an object is ranged only when both cameras "focus at the same area" of it, tested
by the Jaccard index (IoU, eq. 4.19) of its two boxes against a threshold. :func:`match_by_iou`
does that: same class, IoU of the normalized boxes at least ``iou_threshold``, pairs assigned
one-to-one by the Hungarian method maximizing the total IoU of the accepted pairs.

Plain IoU works only for objects near the cameras' convergence point: elsewhere an object's
horizontal position differs between the views by a disparity that depends on its range.
:func:`match_epipolar` (beyond the thesis) removes the disparity the geometry allows. For a
left box centre ``(u1, v1)`` the left camera's ray through it is known (intrinsics, tilts,
baseline: :class:`~dragline_perception.ranging.camera.StereoGeometry`); the points of that ray
whose in-plane range from the baseline mid-point lies in ``[min_range_m, max_range_m]`` and
that are in front of both cameras project into the right image on a segment of the epipolar
line (:func:`epipolar_segment`). Image coordinates along that segment are monotonic in the
depth along the ray, so its horizontal extent is an interval ``[u_lo, u_hi]`` (its hull, should
the range band cut the ray in two when ``min_range_m`` is below half the baseline).

Rule, per (left, right) pair of the same class:

1. clamp the right box's observed centre ``u2`` into ``[u_lo, u_hi]``: ``u* = clip(u2)``,
   the feasible position nearest the observation, and ``(u*, v*)`` the segment's point there;
2. move the right box into the left image: ``x_left = u1 + (x_right - u*) * fx1 / fx2`` and
   ``y_left = v1 + (y_right - v*) * fy1 / fy2`` (the disparity ``u* - u1`` and the small
   vertical shift the geometry predicts are removed; focal-length differences rescaled);
3. require vertical consistency: the moved box's centre at most ``max_vertical_offset`` times
   the mean height of the two boxes from ``v1``, i.e. the right centre near the predicted ``v*``;
4. score = IoU of the left box and the moved right box (pixels; the same as normalized IoU
   in the left image). If ``u2`` is feasible the centres coincide and IoU measures size and
   shape agreement; if not, the remaining offset lowers it.

Then the same threshold and one-to-one Hungarian assignment as :func:`match_by_iou`.

Boxes are ``(N, 4)`` normalized ``xmin, ymin, xmax, ymax`` (``Detection.msg``), labels ``(N,)``
integer class ids (:mod:`dragline_perception.detection.classes`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from dragline_perception.core.boxes import pairwise_iou
from dragline_perception.ranging.camera import (
    PIXEL_CENTRE_OFFSET,
    PinholeIntrinsics,
    StereoGeometry,
)
from dragline_perception.ranging.errors import RangingError

__all__ = [
    "EpipolarSegment",
    "Match",
    "epipolar_segment",
    "iou_matrix",
    "match_by_iou",
    "match_epipolar",
]

_MIN_DEPTH_M = 1e-3  # points must be at least this far in front of camera 2 to project


@dataclass(frozen=True)
class Match:
    """One left/right pair: indices into the inputs and its (shifted, for epipolar) IoU.

    ``disparity_px`` is the horizontal shift removed from the right box, right-image pixels
    minus left-image pixels of the box centres (0 for :func:`match_by_iou`).
    """

    left_index: int
    right_index: int
    iou: float
    disparity_px: float = 0.0


def _as_boxes(boxes: np.ndarray | Sequence[Sequence[float]], name: str) -> np.ndarray:
    array = np.asarray(boxes, dtype=np.float64)
    if array.size == 0:
        return np.zeros((0, 4))
    if array.ndim != 2 or array.shape[1] != 4:
        raise RangingError(
            f"{name} must be (N, 4) xmin, ymin, xmax, ymax; got {array.shape}", "bad_boxes"
        )
    inverted = (array[:, 2] < array[:, 0]) | (array[:, 3] < array[:, 1])
    bad = ~np.isfinite(array).all(axis=1) | inverted
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise RangingError(
            f"{name}[{index}] = {array[index].tolist()} is not a box: it needs finite "
            "xmin <= xmax and ymin <= ymax",
            "bad_boxes",
        )
    return array


def _as_labels(labels: np.ndarray | Sequence[int], count: int, name: str) -> np.ndarray:
    array = np.asarray(labels, dtype=np.int64).reshape(-1)
    if array.shape[0] != count:
        raise RangingError(f"{name} has {array.shape[0]} labels for {count} boxes", "bad_boxes")
    return array


def iou_matrix(
    left_boxes: np.ndarray | Sequence[Sequence[float]],
    right_boxes: np.ndarray | Sequence[Sequence[float]],
) -> np.ndarray:
    """Jaccard index (eq. 4.19) of every left box with every right box, ``(N, M)`` in [0, 1]."""
    return pairwise_iou(_as_boxes(left_boxes, "left_boxes"), _as_boxes(right_boxes, "right_boxes"))


def _check_threshold(iou_threshold: float) -> None:
    if not (math.isfinite(iou_threshold) and 0.0 < iou_threshold <= 1.0):
        raise RangingError(f"iou_threshold = {iou_threshold!r} must be in (0, 1]", "bad_parameter")


def _assign(scores: np.ndarray, eligible: np.ndarray) -> list[tuple[int, int]]:
    """One-to-one pairs maximizing the total score of eligible pairs (Hungarian method).

    Ineligible pairs weigh 0, so assigning one is the same as leaving both unmatched; they are
    dropped from the result.
    """
    if scores.size == 0:
        return []
    weights = np.where(eligible, scores, 0.0)
    rows, cols = linear_sum_assignment(weights, maximize=True)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if eligible[r, c]]


def match_by_iou(
    left_boxes: np.ndarray | Sequence[Sequence[float]],
    left_labels: np.ndarray | Sequence[int],
    right_boxes: np.ndarray | Sequence[Sequence[float]],
    right_labels: np.ndarray | Sequence[int],
    iou_threshold: float = 0.5,
) -> list[Match]:
    """The thesis's matcher: same class and IoU >= ``iou_threshold``, one-to-one by Hungarian.

    Returns matches sorted by left index.
    """
    _check_threshold(iou_threshold)
    left = _as_boxes(left_boxes, "left_boxes")
    right = _as_boxes(right_boxes, "right_boxes")
    same_class = (
        _as_labels(left_labels, len(left), "left_labels")[:, None]
        == _as_labels(right_labels, len(right), "right_labels")[None, :]
    )
    iou = pairwise_iou(left, right)
    pairs = _assign(iou, same_class & (iou >= iou_threshold))
    return [Match(i, j, float(iou[i, j])) for i, j in pairs]


@dataclass(frozen=True)
class EpipolarSegment:
    """Where a left-image point can appear in the right image, for a range interval.

    The left ray is ``P(t) = C1 + t * d`` (world, ``t`` = depth along camera 1's optical axis,
    metres, ``d`` the ray through the pixel scaled to unit depth); in camera 2's frame
    ``P(t) = origin + t * direction``. ``t`` runs over ``[t_near, t_far]``; ``camera`` is
    camera 2's intrinsics.
    """

    camera: PinholeIntrinsics
    origin: tuple[float, float, float]
    direction: tuple[float, float, float]
    t_near: float
    t_far: float

    def pixel_at(self, t: float) -> tuple[float, float]:
        """Right-image pixel ``(u, v)`` of the ray point at depth ``t``."""
        x, y, z = (o + t * d for o, d in zip(self.origin, self.direction, strict=True))
        return self.camera.cx + self.camera.fx * x / z, self.camera.cy + self.camera.fy * y / z

    @property
    def u_range(self) -> tuple[float, float]:
        """``(u_lo, u_hi)``: the segment's horizontal extent, right-image pixels."""
        u_near, u_far = self.pixel_at(self.t_near)[0], self.pixel_at(self.t_far)[0]
        return min(u_near, u_far), max(u_near, u_far)

    def nearest_feasible(self, u_px: float) -> tuple[float, float]:
        """The segment's point ``(u*, v*)`` at column ``u_px`` clamped into ``u_range``.

        ``u`` along the segment is a monotonic (Moebius) function of ``t``, so the clamped
        column has one depth ``t*``, found by inverting it.
        """
        u_lo, u_hi = self.u_range
        u_star = min(max(u_px, u_lo), u_hi)
        k = (u_star - self.camera.cx) / self.camera.fx
        (ox, _, oz), (dx, _, dz) = self.origin, self.direction
        denominator = k * dz - dx
        if abs(denominator) < 1e-12:  # u does not change along the ray (it aims at camera 2)
            t = self.t_near
        else:
            t = min(max((ox - k * oz) / denominator, self.t_near), self.t_far)
        return u_star, self.pixel_at(t)[1]


def _range_roots(a: float, b: float, c: float, range_m: float) -> tuple[float, float] | None:
    """Depths ``t`` where ``a t^2 + 2 b t + c = range_m^2`` (in-plane range), or None."""
    disc = b * b - a * (c - range_m * range_m)
    if disc < 0.0:
        return None
    root = math.sqrt(disc)
    return (-b - root) / a, (-b + root) / a


def epipolar_segment(
    geometry: StereoGeometry,
    left_u_px: float,
    left_v_px: float,
    min_range_m: float,
    max_range_m: float,
) -> EpipolarSegment | None:
    """The feasible right-image segment of a left pixel (see the module docstring), or None.

    None when no point of the left ray has an in-plane range in ``[min_range_m, max_range_m]``
    while in front of the baseline and of camera 2.
    """
    lk = geometry.left
    ray_camera = np.array([(left_u_px - lk.cx) / lk.fx, (left_v_px - lk.cy) / lk.fy, 1.0])
    direction_world = geometry.left_rotation().T @ ray_camera
    if direction_world[1] <= 0.0:  # the ray leaves the baseline backwards (theta1 not in (0, pi))
        return None
    centre = geometry.left_centre()
    # In-plane range from the mid-point: |C1_xy + t d_xy|^2 = a t^2 + 2 b t + c.
    a = float(direction_world[:2] @ direction_world[:2])
    b = float(centre[:2] @ direction_world[:2])
    c = float(centre[:2] @ centre[:2])
    far_roots = _range_roots(a, b, c, max_range_m)
    if far_roots is None or far_roots[1] <= 0.0:
        return None
    t_far = far_roots[1]
    start_range = math.sqrt(c)  # the range of camera 1 itself, x/2
    if start_range > max_range_m:  # the ray enters the range disc from outside
        t_near = far_roots[0]
    elif start_range >= min_range_m:
        t_near = 0.0
    else:  # camera 1 is nearer than min_range_m: the one positive root of the inner circle
        near_roots = _range_roots(a, b, c, min_range_m)
        if near_roots is None:
            return None
        t_near = near_roots[1]
    rotation = geometry.right_rotation()
    origin = rotation @ (centre - geometry.right_centre())
    direction = rotation @ direction_world
    # In front of camera 2: origin_z + t direction_z >= _MIN_DEPTH_M.
    if abs(direction[2]) < 1e-15:
        if origin[2] < _MIN_DEPTH_M:
            return None
    elif direction[2] > 0.0:
        t_near = max(t_near, (_MIN_DEPTH_M - origin[2]) / direction[2])
    else:
        t_far = min(t_far, (_MIN_DEPTH_M - origin[2]) / direction[2])
    if t_near > t_far:
        return None
    return EpipolarSegment(
        geometry.right,
        (float(origin[0]), float(origin[1]), float(origin[2])),
        (float(direction[0]), float(direction[1]), float(direction[2])),
        t_near,
        t_far,
    )


def _to_pixels(boxes: np.ndarray, width: int, height: int) -> np.ndarray:
    scale = np.array([width, height, width, height], dtype=np.float64)
    return boxes * scale - PIXEL_CENTRE_OFFSET


def match_epipolar(
    left_boxes: np.ndarray | Sequence[Sequence[float]],
    left_labels: np.ndarray | Sequence[int],
    right_boxes: np.ndarray | Sequence[Sequence[float]],
    right_labels: np.ndarray | Sequence[int],
    geometry: StereoGeometry,
    *,
    min_range_m: float,
    max_range_m: float,
    iou_threshold: float = 0.5,
    max_vertical_offset: float = 0.25,
) -> list[Match]:
    """IoU matching after removing the disparity the geometry allows (module docstring rule).

    Args:
        left_boxes, left_labels, right_boxes, right_labels: as :func:`match_by_iou`.
        geometry: baseline, intrinsics and the current tilts.
        min_range_m, max_range_m: the in-plane ranges (from the baseline mid-point, metres)
            objects may be at; ``0 <= min_range_m < max_range_m < inf``.
        iou_threshold: least IoU after the shift, in (0, 1].
        max_vertical_offset: largest vertical centre offset from the prediction, as a fraction
            of the mean box height.

    Returns:
        Matches sorted by left index; ``iou`` is the IoU after the shift and ``disparity_px``
        the removed shift ``u* - u1``.
    """
    _check_threshold(iou_threshold)
    if not (math.isfinite(max_range_m) and 0.0 <= min_range_m < max_range_m):
        raise RangingError(
            f"need finite 0 <= min_range_m < max_range_m, got {min_range_m!r}, {max_range_m!r}",
            "bad_parameter",
        )
    if not (math.isfinite(max_vertical_offset) and max_vertical_offset >= 0.0):
        raise RangingError(
            f"max_vertical_offset = {max_vertical_offset!r} must be >= 0", "bad_parameter"
        )
    left_norm = _as_boxes(left_boxes, "left_boxes")
    right_norm = _as_boxes(right_boxes, "right_boxes")
    same_class = (
        _as_labels(left_labels, len(left_norm), "left_labels")[:, None]
        == _as_labels(right_labels, len(right_norm), "right_labels")[None, :]
    )
    left_px = _to_pixels(left_norm, geometry.left.width, geometry.left.height)
    right_px = _to_pixels(right_norm, geometry.right.width, geometry.right.height)
    x_scale = geometry.left.fx / geometry.right.fx
    y_scale = geometry.left.fy / geometry.right.fy
    scores = np.zeros(same_class.shape)
    disparities = np.zeros(same_class.shape)
    for i, (x0, y0, x1, y1) in enumerate(left_px):
        u1, v1 = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        segment = epipolar_segment(geometry, u1, v1, min_range_m, max_range_m)
        if segment is None:
            continue
        for j in np.flatnonzero(same_class[i]):
            rx0, ry0, rx1, ry1 = right_px[j]
            u_star, v_star = segment.nearest_feasible(0.5 * (rx0 + rx1))
            moved = np.array(
                [
                    u1 + (rx0 - u_star) * x_scale,
                    v1 + (ry0 - v_star) * y_scale,
                    u1 + (rx1 - u_star) * x_scale,
                    v1 + (ry1 - v_star) * y_scale,
                ]
            )
            mean_height = 0.5 * ((y1 - y0) + (moved[3] - moved[1]))
            if abs(0.5 * (moved[1] + moved[3]) - v1) > max_vertical_offset * mean_height:
                continue
            scores[i, j] = pairwise_iou(left_px[i : i + 1], moved[None, :])[0, 0]
            disparities[i, j] = u_star - u1
    pairs = _assign(scores, same_class & (scores >= iou_threshold))
    return [Match(i, j, float(scores[i, j]), float(disparities[i, j])) for i, j in pairs]
