"""The Newlands score against the thesis's own Table 3.6 (independent reference: the table's
printed best-fit values and weighted errors)."""

from __future__ import annotations

import numpy as np
import pytest

from dragline_sim.bucket import validation


def test_field_fit_reproduces_the_printed_best_fit_column() -> None:
    # Table 3.6 "Linear Best_Fit" for the experimental rows, in table order
    printed = [117.45, 90.01, 57.59, 77.54, 70.06, 55.10, 109.97, 82.53, 70.06, 80.04]
    slope, intercept = validation.field_fit()
    fitted = slope * validation.FIELD_PAYLOADS[:, 0] + intercept
    # the table's column is 0.065 t above the least-squares line everywhere (its intercept was
    # rounded); the slope agrees to the printed digits
    np.testing.assert_allclose(fitted, printed, atol=0.08)
    assert slope == pytest.approx((117.45 - 55.10) / (2020 - 1770), rel=1e-3)


def test_score_reproduces_the_thesis_weighted_errors() -> None:
    field = validation.weighted_error_pct(*validation.FIELD_PAYLOADS.T)
    thesis = validation.weighted_error_pct(*validation.THESIS_SIMULATION.T)
    # within 0.05 points: the thesis scored against its rounded best-fit column (10.27 and 16.51
    # here against 10.26 and 16.55 printed)
    assert field == pytest.approx(validation.FIELD_SELF_ERROR_PCT, abs=0.05)
    assert thesis == pytest.approx(validation.THESIS_WEIGHTED_ERROR_PCT, abs=0.05)


def test_validation_runs_give_repeated_densities_new_seeds() -> None:
    runs = validation.validation_runs()
    assert runs == [(1960.0, 0), (1960.0, 1), (1900.0, 0), (1900.0, 1), (1850.0, 0), (1930.0, 0)]
    assert len(validation.validation_runs(seeds_per_density=2)) == 12


def test_error_against_field_points_of_the_field_fit_itself() -> None:
    # payloads exactly on the field's best fit: the direct error is the field's own scatter,
    # mean |fit - field| / mean field
    slope, intercept = validation.field_fit()
    density = np.array([1800.0, 2000.0])
    direct = validation.error_against_field_points_pct(density, slope * density + intercept)
    field = validation.FIELD_PAYLOADS
    expected = (
        100 * np.mean(np.abs(slope * field[:, 0] + intercept - field[:, 1])) / field[:, 1].mean()
    )
    assert direct == pytest.approx(expected)


def test_filling_shape_recognises_slow_start_steady_rise_and_slowing() -> None:
    distance = np.linspace(0, 20, 101)
    s_curve = 80 / (1 + np.exp(-(distance - 10) / 2.5))  # logistic: slow, fast, slow
    linear = 4.0 * distance
    assert validation.filling_shape(distance, s_curve)["matches_field_shape"]
    assert not validation.filling_shape(distance, linear**2)["matches_field_shape"]
