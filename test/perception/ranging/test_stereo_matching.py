"""View matching: IoU (eq. 4.19), Hungarian assignment and the epipolar-aware variant.

Scenes are built by projecting world boxes (cuboids) into both pinhole cameras, so the true
left/right correspondence is known.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from dragline_perception.ranging.camera import PinholeIntrinsics, StereoGeometry
from dragline_perception.ranging.errors import RangingError
from dragline_perception.ranging.matching import (
    epipolar_segment,
    iou_matrix,
    match_by_iou,
    match_epipolar,
)

CAMERA = PinholeIntrinsics(fx=1000.0, fy=1000.0, cx=639.5, cy=359.5, width=1280, height=720)
# Tilts of 84 degrees over a 10 m baseline converge 47.6 m in front of the mid-point.
GEOMETRY = StereoGeometry(10.0, CAMERA, CAMERA, math.radians(84.0), math.radians(84.0))
RANGES = {"min_range_m": 5.0, "max_range_m": 600.0}


def project_box(
    geometry: StereoGeometry, centre: tuple[float, float, float], size: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Normalized left and right boxes of a world cuboid (centre and size in metres)."""
    corners = np.array(
        list(
            itertools.product(*[(c - s / 2, c + s / 2) for c, s in zip(centre, size, strict=True)])
        )
    )
    boxes = []
    for project, camera in (
        (geometry.project_left, geometry.left),
        (geometry.project_right, geometry.right),
    ):
        pixels = project(corners)
        x0, y0 = camera.pixel_to_normalized(*pixels.min(axis=0))
        x1, y1 = camera.pixel_to_normalized(*pixels.max(axis=0))
        boxes.append(np.array([x0, y0, x1, y1]))
    return boxes[0], boxes[1]


def test_iou_hand_cases() -> None:
    # Reference: areas computed by hand.
    left = [[0.0, 0.0, 0.2, 0.2], [0.0, 0.0, 0.4, 0.4], [0.5, 0.5, 0.5, 0.7]]
    right = [[0.1, 0.0, 0.3, 0.2], [0.1, 0.1, 0.3, 0.3], [0.2, 0.0, 0.4, 0.2], [0.0, 0.0, 0.2, 0.2]]
    iou = iou_matrix(left, right)
    assert iou.shape == (3, 4)
    assert iou[0, 0] == pytest.approx(0.02 / 0.06)  # half overlap
    assert iou[1, 1] == pytest.approx(0.04 / 0.16)  # contained
    assert iou[0, 2] == 0.0  # edges touch
    assert iou[0, 3] == pytest.approx(1.0)  # identical
    assert (iou[2] == 0.0).all()  # zero-area box
    assert iou_matrix(np.zeros((0, 4)), right).shape == (0, 4)


def test_bad_boxes_rejected_naming_the_box() -> None:
    # Reference: hand-made inverted and non-finite boxes.
    with pytest.raises(RangingError, match=r"right_boxes\[1\]"):
        iou_matrix([[0, 0, 1, 1]], [[0, 0, 1, 1], [0.5, 0, 0.4, 1]])
    with pytest.raises(RangingError, match=r"left_boxes\[0\]"):
        match_by_iou([[0, 0, math.nan, 1]], [0], [[0, 0, 1, 1]], [0])
    with pytest.raises(RangingError, match="labels"):
        match_by_iou([[0, 0, 1, 1]], [0, 1], [[0, 0, 1, 1]], [0])
    with pytest.raises(RangingError, match="iou_threshold"):
        match_by_iou([[0, 0, 1, 1]], [0], [[0, 0, 1, 1]], [0], iou_threshold=0.0)


def _strip(x0: float, x1: float) -> list[float]:
    return [x0, 0.0, x1, 0.5]


def test_hungarian_beats_greedy() -> None:
    # Reference: hand IoUs. Greedy takes L0-R0 (0.818) and leaves L1-R1 (0.379 < 0.5): one pair.
    # The best one-to-one assignment is L0-R1 (0.667) and L1-R0 (0.739): two pairs.
    left = [_strip(0.10, 0.30), _strip(0.15, 0.35)]
    right = [_strip(0.12, 0.32), _strip(0.06, 0.26)]
    iou = iou_matrix(left, right)
    np.testing.assert_allclose(iou, [[0.18 / 0.22, 0.16 / 0.24], [0.17 / 0.23, 0.11 / 0.29]])
    matches = match_by_iou(left, [3, 3], right, [3, 3])
    assert [(m.left_index, m.right_index) for m in matches] == [(0, 1), (1, 0)]
    assert matches[0].iou == pytest.approx(0.16 / 0.24)


def test_assignment_is_optimal_against_brute_force() -> None:
    # Reference: exhaustive search over all one-to-one assignments of small random scenes.
    rng = np.random.default_rng(3)
    for _ in range(60):
        n, m = (int(k) for k in rng.integers(1, 5, size=2))
        centres = rng.uniform(0.3, 0.7, size=(n + m, 2))
        half = rng.uniform(0.05, 0.15, size=(n + m, 2))
        boxes = np.hstack([centres - half, centres + half])
        left, right = boxes[:n], boxes[n:]
        labels_left, labels_right = rng.integers(0, 2, n), rng.integers(0, 2, m)
        iou = iou_matrix(left, right)
        eligible = (labels_left[:, None] == labels_right[None, :]) & (iou >= 0.3)
        best = 0.0
        for perm in itertools.permutations(range(max(n, m)), min(n, m)):
            pairs = [(i, j) if n <= m else (j, i) for i, j in enumerate(perm)]
            best = max(best, sum(iou[i, j] for i, j in pairs if eligible[i, j]))
        matches = match_by_iou(left, labels_left, right, labels_right, iou_threshold=0.3)
        assert sum(mt.iou for mt in matches) == pytest.approx(best)
        assert all(eligible[mt.left_index, mt.right_index] for mt in matches)
        assert len({mt.right_index for mt in matches}) == len(matches)


def test_class_gating_and_threshold() -> None:
    # Reference: identical boxes of different classes never match; the threshold is inclusive.
    box = [0.2, 0.2, 0.4, 0.4]
    assert match_by_iou([box], [1], [box], [2]) == []
    shifted = [0.25, 0.2, 0.45, 0.4]  # IoU 0.15 / 0.25 = 0.6
    assert len(match_by_iou([box], [1], [shifted], [1], iou_threshold=0.6 - 1e-12)) == 1
    assert match_by_iou([box], [1], [shifted], [1], iou_threshold=0.61) == []
    # A same-class partner is taken over a better-overlapping one of another class.
    matches = match_by_iou([box], [1], [box, shifted], [2, 1])
    assert [(m.left_index, m.right_index) for m in matches] == [(0, 1)]


@pytest.mark.parametrize(
    ("min_range", "max_range"),
    [(30.0, 300.0), (0.0, 50.0), (3.0, 20.0), (4.7, 4.9)],  # camera 1 inside, outside the band
)
def test_epipolar_segment_bounds_the_projected_ray(min_range: float, max_range: float) -> None:
    # Reference: dense samples of the left ray projected into the right camera.
    u1, v1 = 900.0, 300.0
    segment = epipolar_segment(GEOMETRY, u1, v1, min_range, max_range)
    assert segment is not None
    ray = GEOMETRY.left_rotation().T @ np.array([(u1 - 639.5) / 1000, (v1 - 359.5) / 1000, 1.0])
    depths = np.linspace(0.0, 400.0, 400_001)
    points = GEOMETRY.left_centre() + depths[:, None] * ray
    in_plane = np.hypot(points[:, 0], points[:, 1])
    feasible = (in_plane >= min_range) & (in_plane <= max_range)
    feasible &= GEOMETRY.to_right_camera(points)[:, 2] > 1e-3
    u2 = GEOMETRY.project_right(points[feasible])[:, 0]
    u_lo, u_hi = segment.u_range
    assert u_lo == pytest.approx(u2.min(), rel=1e-3, abs=0.5)
    assert u_hi == pytest.approx(u2.max(), rel=1e-3, abs=0.5)
    # The segment's point at a projected column is the projected point itself.
    k = int(np.flatnonzero(feasible)[feasible.sum() // 2])
    expected = GEOMETRY.project_right(points[k])[0]
    np.testing.assert_allclose(segment.nearest_feasible(expected[0]), expected, atol=1e-6)


def test_epipolar_segment_empty_when_the_ray_misses_the_band() -> None:
    # Reference: this ray passes 4.68 m from the mid-point (x/2 sin(theta1)), so never within 4 m.
    assert epipolar_segment(GEOMETRY, 900.0, 300.0, 0.0, 4.0) is None
    # A ray pointing behind the baseline (bearing beyond the tilt) has no feasible point.
    assert (
        epipolar_segment(GEOMETRY, 639.5 + 1000.0 * math.tan(math.radians(85.0)), 300.0, 0.0, 100.0)
        is None
    )


def test_far_off_centre_object_matched_only_by_epipolar() -> None:
    # Reference: one cuboid projected into both cameras, far beyond the convergence point.
    left, right = project_box(GEOMETRY, (30.0, 250.0, 2.0), (5.0, 4.0, 4.0))
    assert iou_matrix([left], [right])[0, 0] < 0.05
    assert match_by_iou([left], [5], [right], [5]) == []
    matches = match_epipolar([left], [5], [right], [5], GEOMETRY, **RANGES)
    assert len(matches) == 1 and matches[0].iou > 0.8
    assert abs(matches[0].disparity_px) > 50.0


def test_near_convergence_both_matchers_agree() -> None:
    # Reference: an object at the convergence point looks the same in both views.
    left, right = project_box(GEOMETRY, (0.0, 47.6, 0.0), (3.0, 3.0, 3.0))
    assert len(match_by_iou([left], [0], [right], [0])) == 1
    assert len(match_epipolar([left], [0], [right], [0], GEOMETRY, **RANGES)) == 1


def test_no_false_match_between_objects_at_different_heights() -> None:
    # Reference: two same-class cuboids at the same ground position, one above the other.
    low_l, low_r = project_box(GEOMETRY, (20.0, 150.0, 1.5), (4.0, 4.0, 3.0))
    high_l, high_r = project_box(GEOMETRY, (20.0, 150.0, 7.5), (4.0, 4.0, 3.0))
    # Only the low one in the left view, only the high one in the right view: no match.
    assert match_epipolar([low_l], [2], [high_r], [2], GEOMETRY, **RANGES) == []
    # Both in both views (right order swapped): each pairs with itself.
    matches = match_epipolar([low_l, high_l], [2, 2], [high_r, low_r], [2, 2], GEOMETRY, **RANGES)
    assert [(m.left_index, m.right_index) for m in matches] == [(0, 1), (1, 0)]


def test_vertical_gate_rejects_overlapping_but_offset_boxes() -> None:
    # Reference: a tall object and one 1/3 of its height higher: IoU about 0.5 passes a 0.4
    # threshold, the vertical-consistency gate (0.25 of the height) does not.
    a_l, _ = project_box(GEOMETRY, (20.0, 150.0, 3.0), (4.0, 4.0, 6.0))
    _, b_r = project_box(GEOMETRY, (20.0, 150.0, 5.0), (4.0, 4.0, 6.0))
    loose = match_epipolar(
        [a_l], [2], [b_r], [2], GEOMETRY, **RANGES, iou_threshold=0.4, max_vertical_offset=1.0
    )
    assert len(loose) == 1 and loose[0].iou > 0.4
    assert match_epipolar([a_l], [2], [b_r], [2], GEOMETRY, **RANGES, iou_threshold=0.4) == []


def test_measure_both_matchers_on_random_scenes() -> None:
    # Reference: projected scenes with known correspondence (3 objects a frame, 60 frames).
    rng = np.random.default_rng(7)
    counts = {"iou": [0, 0], "epipolar": [0, 0]}  # [correct, wrong]
    total = 0
    for _ in range(60):
        lefts, rights, labels = [], [], []
        for _ in range(3):
            depth = rng.uniform(20.0, 400.0)
            lateral = rng.uniform(-0.25, 0.25) * depth
            left, right = project_box(GEOMETRY, (lateral, depth, rng.uniform(0, 6)), (4, 4, 3))
            lefts.append(left)
            rights.append(right)
            labels.append(int(rng.integers(0, 3)))
        order = rng.permutation(3)
        right_boxes = [rights[k] for k in order]
        right_labels = [labels[k] for k in order]
        total += 3
        for name, matches in (
            ("iou", match_by_iou(lefts, labels, right_boxes, right_labels)),
            (
                "epipolar",
                match_epipolar(lefts, labels, right_boxes, right_labels, GEOMETRY, **RANGES),
            ),
        ):
            for m in matches:
                counts[name][0 if order[m.right_index] == m.left_index else 1] += 1
    iou_recall = counts["iou"][0] / total
    epipolar_recall = counts["epipolar"][0] / total
    # Measured (seed 7): plain IoU finds only objects near the 47.6 m convergence point.
    assert iou_recall < 0.3
    assert epipolar_recall > 0.9
    assert counts["iou"][1] == 0 and counts["epipolar"][1] <= 2
