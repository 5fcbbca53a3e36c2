"""Per-target regressors: metrics by hand, the polynomial baseline, XGBoost against it."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SMALL_SEARCH

from dragline_sim.calibration import CalibrationDataError, SearchSettings
from dragline_sim.calibration.models import (
    duplicate_groups,
    fit_polynomial,
    fit_target,
    r2_score,
    rmse,
    search_space,
    train_test_indices,
)
from dragline_sim.calibration.reference import CARET_XGBTREE_RANGES


def test_rmse_and_r2_by_hand():
    y, p = np.array([1.0, 2.0, 3.0, 4.0]), np.array([1.0, 2.0, 4.0, 3.0])
    assert rmse(y, p) == pytest.approx(np.sqrt(0.5))
    assert r2_score(y, p) == pytest.approx(1 - 2.0 / 5.0)
    assert np.isnan(r2_score(np.ones(3), np.ones(3)))


def test_polynomial_recovers_an_exact_linear_in_features_map():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 4))
    w, b = np.array([1.5, -2.0, 0.25, 3.0]), 0.7
    model = fit_polynomial(x, x @ w + b)
    np.testing.assert_allclose(model.coefficients, w, atol=1e-10)
    assert model.intercept == pytest.approx(b)


def test_duplicates_stay_on_one_side_of_the_split():
    x = np.repeat(np.arange(30.0).reshape(-1, 1), 2, axis=0)  # every row twice
    groups = duplicate_groups(x)
    assert groups.max() + 1 == 30
    train, test = train_test_indices(groups, 0.2, seed=0)
    assert not set(groups[train]) & set(groups[test])
    assert len(test) == 12 and len(train) + len(test) == 60


def test_search_space_spans_the_caret_ranges():
    space = search_space(CARET_XGBTREE_RANGES)
    rng = np.random.default_rng(0)
    eta = space["learning_rate"].rvs(2000, random_state=rng)
    rounds = space["n_estimators"].rvs(2000, random_state=rng)
    assert 0.001 <= eta.min() and eta.max() <= 0.6
    assert rounds.min() >= 1 and rounds.max() <= 1000 and rounds.dtype.kind == "i"


def test_xgboost_beats_the_polynomial_on_a_steep_smooth_map(small_training):
    for target, fit in small_training.fits.items():
        assert fit.xgboost_metrics.rmse < 0.3 * fit.polynomial_metrics.rmse, target
        assert fit.xgboost_metrics.r2 > 0.95, target
        assert set(fit.xgboost.params) == set(CARET_XGBTREE_RANGES)
        assert fit.xgboost_metrics.n == len(small_training.test_index) == 60


def test_constant_target_needs_no_search():
    rng = np.random.default_rng(1)
    x = rng.uniform(size=(40, 3))
    train, test = np.arange(30), np.arange(30, 40)
    fit = fit_target(x, np.ones(40), train, test, SMALL_SEARCH)
    np.testing.assert_allclose(fit.xgboost_predicted, 1.0)
    assert fit.xgboost.params == {} and np.isnan(fit.xgboost_metrics.r2)


def test_settings_and_too_few_rows_are_refused():
    with pytest.raises(CalibrationDataError, match="test_fraction"):
        SearchSettings(test_fraction=1.0)
    with pytest.raises(CalibrationDataError, match="exactly"):
        SearchSettings(ranges={"eta": (0.1, 0.2)})
    x = np.arange(8.0).reshape(-1, 1)
    with pytest.raises(CalibrationDataError, match="folds"):
        fit_target(x, x[:, 0] ** 2, np.arange(6), np.arange(6, 8), SearchSettings(n_iter=1))
