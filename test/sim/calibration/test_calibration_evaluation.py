"""Cumulative gains on a hand example; partial dependence and learning curves checked by hand."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SMALL_SEARCH

from dragline_sim.calibration import (
    CalibrationDataError,
    cumulative_gains,
    learning_curve_rmse,
    partial_dependence_curve,
)
from dragline_sim.calibration.features import FeatureMatrix


def test_cumulative_gains_hand_example():
    # Seven rows, bins of three: sorted by actual -> (1,2,3), (4,5,6), (7).
    actual = [5.0, 1.0, 7.0, 3.0, 2.0, 6.0, 4.0]
    predicted = [50.0, 10.0, 70.0, 30.0, 20.0, 60.0, 40.0]
    g = cumulative_gains(actual, predicted, bin_size=3)
    np.testing.assert_allclose(g.actual_mean, [2.0, 5.0, 7.0])
    np.testing.assert_allclose(g.predicted_mean, [20.0, 50.0, 70.0])
    np.testing.assert_array_equal(g.counts, [3, 3, 1])


def test_cumulative_gains_sorted_by_prediction():
    actual = [1.0, 2.0, 3.0, 4.0]
    predicted = [4.0, 3.0, 2.0, 1.0]  # anti-correlated
    by_actual = cumulative_gains(actual, predicted, bin_size=2)
    by_prediction = cumulative_gains(actual, predicted, bin_size=2, sort_by="predicted")
    np.testing.assert_allclose(by_actual.actual_mean, [1.5, 3.5])
    np.testing.assert_allclose(by_actual.predicted_mean, [3.5, 1.5])
    np.testing.assert_allclose(by_prediction.actual_mean, [3.5, 1.5])
    np.testing.assert_allclose(by_prediction.predicted_mean, [1.5, 3.5])


def test_cumulative_gains_ten_row_bins_of_170_rows():
    rng = np.random.default_rng(0)
    y = rng.normal(size=170)
    g = cumulative_gains(y, y + 1.0)
    assert g.actual_mean.size == 17 and np.all(np.diff(g.actual_mean) > 0)
    np.testing.assert_allclose(g.predicted_mean - g.actual_mean, 1.0)


def test_cumulative_gains_refuses_bad_input():
    with pytest.raises(CalibrationDataError, match="sort_by"):
        cumulative_gains([1.0], [1.0], sort_by="rank")
    with pytest.raises(CalibrationDataError, match="equal"):
        cumulative_gains([1.0, 2.0], [1.0])


def test_partial_dependence_is_the_mean_prediction_with_the_column_set(small_training):
    fit = small_training.fits["effective_modulus"]
    features = FeatureMatrix(
        small_training.features.values[small_training.test_index], small_training.features.names
    )
    pd = partial_dependence_curve(fit.xgboost.estimator, features, "fric_coeff", 8)
    column = features.names.index("fric_coeff")
    for value, average in zip(pd.grid, pd.average, strict=True):
        x = features.values.copy()
        x[:, column] = value
        assert average == pytest.approx(float(fit.xgboost.estimator.predict(x).mean()), rel=1e-5)
    # E* of the synthetic map steps up with mu_f
    assert pd.average[-1] - pd.average[0] > 3.0


def test_learning_curve_has_one_rmse_per_size(small_training):
    fit = small_training.fits["friction"]
    train = small_training.train_index
    curve = learning_curve_rmse(
        small_training.features.values[train],
        small_training.targets["friction"][train],
        fit.xgboost.params,
        SMALL_SEARCH,
        train_fractions=(0.2, 0.6, 1.0),
    )
    assert curve.train_sizes.tolist() == sorted(curve.train_sizes.tolist())
    assert curve.xgboost_rmse.shape == curve.polynomial_rmse.shape == (3,)
    assert curve.xgboost_rmse[-1] < curve.xgboost_rmse[0]
    assert curve.xgboost_rmse[-1] < curve.polynomial_rmse[-1]
