"""Triangulation of eq. 4.18 against direct geometry, finite differences and Monte Carlo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dragline_perception.ranging.errors import RangingError
from dragline_perception.ranging.triangulation import (
    AngleCase,
    classify_angles,
    range_jacobian,
    solve_law_of_sines,
    solve_thesis_cases,
    triangulate,
    try_triangulate,
)

BASELINE = 12.0


def angles_of(offset: float, height: float, baseline: float = BASELINE) -> tuple[float, float]:
    """Reference: interior angles at the cameras (-x/2, 0), (x/2, 0) toward (offset, height)."""
    theta1 = math.atan2(height, offset + 0.5 * baseline)
    theta2 = math.atan2(height, 0.5 * baseline - offset)
    return theta1, theta2


# (X, H) points in each case region: between the perpendiculars, beyond the left camera,
# beyond the right camera, near and far, including a nearly-parallel far object.
POINTS = {
    AngleCase.BOTH_ACUTE: [(0.0, 30.0), (-4.0, 5.0), (5.9, 200.0), (-1.0, 0.2), (2.0, 5000.0)],
    AngleCase.LEFT_OBTUSE: [(-6.5, 40.0), (-30.0, 3.0), (-500.0, 800.0), (-6.0001, 10.0)],
    AngleCase.RIGHT_OBTUSE: [(6.5, 40.0), (30.0, 3.0), (500.0, 800.0), (6.0001, 10.0)],
}


def _close(actual: float, expected: float, scale: float) -> bool:
    return abs(actual - expected) <= 1e-9 * scale


@pytest.mark.parametrize(
    ("case", "point"), [(case, point) for case, points in POINTS.items() for point in points]
)
def test_every_case_matches_direct_geometry(case: AngleCase, point: tuple[float, float]) -> None:
    # Reference: the constructed object point; angles from atan2, triangulated back.
    offset, height = point
    theta1, theta2 = angles_of(offset, height)
    assert classify_angles(theta1, theta2) is case
    distance = math.hypot(offset, height)
    got_case, case_x, case_h = solve_thesis_cases(theta1, theta2, BASELINE)
    unified_x, unified_h = solve_law_of_sines(theta1, theta2, BASELINE)
    result = triangulate(theta1, theta2, BASELINE)
    assert got_case is case
    for h in (case_h, unified_h, result.perpendicular_distance_m):
        assert _close(h, height, height)
    for x in (case_x, unified_x, result.offset_m):
        assert _close(x, offset, max(abs(offset), BASELINE))
    assert _close(math.hypot(case_x, case_h), distance, distance)
    assert _close(result.range_m, distance, distance)
    assert result.valid and result.reason == ""


@pytest.mark.parametrize(
    ("offset", "case"),
    [(-0.5 * BASELINE, AngleCase.LEFT_RIGHT_ANGLE), (0.5 * BASELINE, AngleCase.RIGHT_RIGHT_ANGLE)],
)
def test_right_angle_boundary_straight_in_front_of_a_camera(offset: float, case: AngleCase) -> None:
    # Reference: object straight in front of one camera; H = x * tan(other angle) by hand.
    height = 25.0
    theta1, theta2 = angles_of(offset, height)
    if case is AngleCase.LEFT_RIGHT_ANGLE:
        theta1 = math.pi / 2
    else:
        theta2 = math.pi / 2
    got_case, x, h = solve_thesis_cases(theta1, theta2, BASELINE)
    assert got_case is case
    assert _close(h, height, height) and _close(x, offset, BASELINE)
    unified_x, unified_h = solve_law_of_sines(theta1, theta2, BASELINE)
    assert _close(unified_h, height, height) and _close(unified_x, offset, BASELINE)


def test_case_and_unified_forms_agree_on_a_grid() -> None:
    # Reference: the two forms against each other and the reconstructed point over a dense grid.
    rng = np.random.default_rng(4)
    for _ in range(400):
        theta1 = rng.uniform(0.01, math.pi - 0.02)
        theta2 = rng.uniform(0.005, math.pi - theta1 - 0.005)
        _, case_x, case_h = solve_thesis_cases(theta1, theta2, BASELINE)
        x, h = solve_law_of_sines(theta1, theta2, BASELINE)
        scale = math.hypot(x, h)
        assert _close(case_h, h, scale) and _close(case_x, x, scale)
        # The point found must see both cameras at the given angles.
        back1, back2 = angles_of(x, h)
        assert abs(back1 - theta1) < 1e-9 and abs(back2 - theta2) < 1e-9


@pytest.mark.parametrize(
    ("theta1", "theta2", "baseline", "code", "words"),
    [
        (1.6, 1.6, BASELINE, "parallel_rays", "do not converge"),  # diverging
        (1.2, math.pi - 1.2, BASELINE, "parallel_rays", "parallel"),  # exactly parallel
        (1.2, math.pi - 1.2 - 5e-4, BASELINE, "parallel_rays", "too far"),  # below 1 mrad
        (0.0, 1.0, BASELINE, "angle_out_of_range", "theta1"),
        (1.0, math.pi, BASELINE, "angle_out_of_range", "theta2"),
        (-0.3, 1.0, BASELINE, "angle_out_of_range", "outside"),
        (math.nan, 1.0, BASELINE, "non_finite_angle", "theta1"),
        (1.0, math.inf, BASELINE, "non_finite_angle", "theta2"),
        (1.0, 1.0, 0.0, "bad_baseline", "baseline"),
        (1.0, 1.0, -3.0, "bad_baseline", "positive"),
        (1.0, 1.0, math.nan, "bad_baseline", "finite"),
    ],
)
def test_degenerate_inputs_are_rejected_with_a_reason(
    theta1: float, theta2: float, baseline: float, code: str, words: str
) -> None:
    # Reference: hand-picked invalid inputs and the words their message must contain.
    with pytest.raises(RangingError, match=words) as caught:
        triangulate(theta1, theta2, baseline)
    assert caught.value.code == code
    result = try_triangulate(theta1, theta2, baseline)
    assert not result.valid and result.code == code and words in result.reason
    assert math.isnan(result.range_m) and math.isnan(result.range_sigma_m)


def test_bad_sigma_and_convergence_parameter_rejected() -> None:
    # Reference: hand cases.
    with pytest.raises(RangingError, match="theta1_sigma_rad") as caught:
        triangulate(1.0, 1.0, BASELINE, theta1_sigma_rad=-1e-3)
    assert caught.value.code == "bad_sigma"
    with pytest.raises(RangingError, match="min_convergence"):
        triangulate(1.0, 1.0, BASELINE, min_convergence_rad=math.pi)
    assert triangulate(1.2, math.pi - 1.2 - 5e-4, BASELINE, min_convergence_rad=1e-4).valid


@pytest.mark.parametrize("point", [(0.0, 30.0), (-20.0, 15.0), (40.0, 60.0), (3.0, 400.0)])
def test_jacobian_matches_finite_differences(point: tuple[float, float]) -> None:
    # Reference: central finite differences of the case-form solution (the other formula).
    theta1, theta2 = angles_of(*point)
    jacobian = range_jacobian(theta1, theta2, BASELINE)

    def solve(args: np.ndarray) -> np.ndarray:
        _, x, h = solve_thesis_cases(*args)
        return np.array([x, h, math.hypot(x, h)])

    base = np.array([theta1, theta2, BASELINE])
    for column, step in enumerate((1e-6, 1e-6, 1e-5)):
        delta = np.zeros(3)
        delta[column] = step
        numeric = (solve(base + delta) - solve(base - delta)) / (2 * step)
        np.testing.assert_allclose(jacobian[:, column], numeric, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("point", [(0.0, 30.0), (-25.0, 20.0), (2.0, 150.0)])
def test_sigma_matches_monte_carlo(point: tuple[float, float]) -> None:
    # Reference: standard deviation of S and H over 200k noisy angle/baseline samples.
    theta1, theta2 = angles_of(*point)
    sigma1, sigma2, sigma_x = 2e-4, 3e-4, 2e-3
    result = triangulate(
        theta1,
        theta2,
        BASELINE,
        theta1_sigma_rad=sigma1,
        theta2_sigma_rad=sigma2,
        baseline_sigma_m=sigma_x,
    )
    rng = np.random.default_rng(11)
    n = 200_000
    t1 = theta1 + sigma1 * rng.standard_normal(n)
    t2 = theta2 + sigma2 * rng.standard_normal(n)
    x = BASELINE + sigma_x * rng.standard_normal(n)
    denominator = np.sin(t1 + t2)
    h = x * np.sin(t1) * np.sin(t2) / denominator
    offset = 0.5 * x * np.sin(t2 - t1) / denominator
    s = np.hypot(offset, h)
    assert result.range_sigma_m == pytest.approx(float(s.std()), rel=0.02)
    assert result.perpendicular_sigma_m == pytest.approx(float(h.std()), rel=0.02)


def test_zero_sigmas_give_zero_uncertainty() -> None:
    # Reference: no input noise, no output noise.
    result = triangulate(1.4, 1.5, BASELINE)
    assert result.range_sigma_m == 0.0 and result.perpendicular_sigma_m == 0.0
