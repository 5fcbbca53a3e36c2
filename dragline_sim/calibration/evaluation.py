"""How good a calibration regressor is: the thesis's diagnostic curves (3.2.4, 5.1, 5.2).

* :func:`cumulative_gains` (Figures 5.3, 5.6): rows ordered by the actual value, as the thesis
  describes ("first ordering the actual parameter values in ascending order"), or by the
  prediction; then grouped into bins of 10 successive rows, each plotted at the bin's mean actual
  and mean predicted value.
* :func:`learning_curve_rmse` (Figures 3.15, 3.16): cross-validated RMSE against the number of
  training rows, for XGBoost (fixed, tuned hyper-parameters) and the polynomial baseline.
* :func:`partial_dependence_curve` (Figures 5.9-5.12): sklearn's ``partial_dependence`` on one
  feature column, the others held at their data values (as R's ``pdp`` on the model matrix: a
  derived column such as E_sm^2 is held, not recomputed).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.inspection import partial_dependence
from sklearn.linear_model import LinearRegression
from sklearn.model_selection import GroupKFold, learning_curve

from dragline_sim.calibration.errors import CalibrationDataError
from dragline_sim.calibration.features import FeatureMatrix
from dragline_sim.calibration.models import (
    THESIS_TO_SKLEARN,
    SearchSettings,
    duplicate_groups,
    log_target_regressor,
    make_xgboost,
)

__all__ = [
    "CumulativeGains",
    "LearningCurve",
    "PartialDependence",
    "cumulative_gains",
    "learning_curve_rmse",
    "partial_dependence_curve",
]


@dataclass(frozen=True)
class CumulativeGains:
    """Bin means of a cumulative-gains chart; arrays of shape (bins,).

    Attributes:
        actual_mean, predicted_mean: mean actual and predicted value of each bin, in order.
        counts: rows per bin (``bin_size``; the last bin holds the remainder).
    """

    actual_mean: np.ndarray
    predicted_mean: np.ndarray
    counts: np.ndarray


@dataclass(frozen=True)
class LearningCurve:
    """Mean cross-validated RMSE (target unit) per training size; arrays of shape (sizes,)."""

    train_sizes: np.ndarray
    xgboost_rmse: np.ndarray
    polynomial_rmse: np.ndarray


@dataclass(frozen=True)
class PartialDependence:
    """The average prediction (``average``) over the data with ``feature`` set to each ``grid``."""

    feature: str
    grid: np.ndarray
    average: np.ndarray


def cumulative_gains(
    actual: Sequence[float] | np.ndarray,
    predicted: Sequence[float] | np.ndarray,
    bin_size: int = 10,
    sort_by: str = "actual",
) -> CumulativeGains:
    """Bin means of rows ordered ascending by ``sort_by`` (``"actual"`` or ``"predicted"``).

    Ties keep their input order (stable sort).
    """
    y = np.asarray(actual, dtype=np.float64)
    p = np.asarray(predicted, dtype=np.float64)
    if y.ndim != 1 or y.shape != p.shape or y.size == 0:
        raise CalibrationDataError(f"actual {y.shape} and predicted {p.shape}: need equal (n>0,)")
    if bin_size < 1:
        raise CalibrationDataError(f"bin_size must be at least 1, got {bin_size}")
    if sort_by not in ("actual", "predicted"):
        raise CalibrationDataError(f"sort_by must be 'actual' or 'predicted', got {sort_by!r}")
    order = np.argsort(y if sort_by == "actual" else p, kind="stable")
    starts = np.arange(0, y.size, bin_size)
    counts = np.minimum(bin_size, y.size - starts)
    return CumulativeGains(
        actual_mean=np.add.reduceat(y[order], starts) / counts,
        predicted_mean=np.add.reduceat(p[order], starts) / counts,
        counts=counts,
    )


def learning_curve_rmse(
    features: np.ndarray,
    target: np.ndarray,
    params: Mapping[str, float],
    settings: SearchSettings,
    train_fractions: Sequence[float] = tuple(np.linspace(0.1, 1.0, 10)),
    groups: np.ndarray | None = None,
    log_target: bool = False,
) -> LearningCurve:
    """Cross-validated RMSE of both regressors on growing subsets of the (training) rows.

    Args:
        features, target: the training rows, shapes (n, m) and (n,).
        params: XGBoost hyper-parameters by Table 3.1 name (a tuned model's ``params``).
        settings: folds (``cv_folds``), seed, threads and processes (``search_jobs``).
        train_fractions: shares of a fold's training rows to fit on.
        groups: rows that stay in one fold (the training's groups); by default, rows with
            identical features.
        log_target: XGBoost learns ln(target), as the tuned model did (RMSE on the target).
    """
    x, y = np.asarray(features, dtype=np.float64), np.asarray(target, dtype=np.float64)
    cv = GroupKFold(n_splits=settings.cv_folds, shuffle=True, random_state=settings.seed)
    groups = duplicate_groups(x) if groups is None else np.asarray(groups)
    xgb = make_xgboost(settings, **{THESIS_TO_SKLEARN[k]: v for k, v in params.items()})
    if log_target:
        xgb = log_target_regressor(xgb)
    curves = {}
    for name, estimator in (("xgboost", xgb), ("polynomial", LinearRegression())):
        sizes, _, valid = learning_curve(
            estimator,
            x,
            y,
            groups=groups,
            train_sizes=np.asarray(train_fractions),
            cv=cv,
            scoring="neg_root_mean_squared_error",
            shuffle=True,
            random_state=settings.seed,
            n_jobs=settings.search_jobs,
        )
        curves[name] = -valid.mean(axis=1)
    return LearningCurve(np.asarray(sizes), curves["xgboost"], curves["polynomial"])


def partial_dependence_curve(
    estimator, features: FeatureMatrix, name: str, grid_resolution: int = 50
) -> PartialDependence:
    """Partial dependence of ``estimator``'s prediction on the feature column ``name``."""
    if name not in features.names:
        raise CalibrationDataError(f"no feature {name!r}; features: {features.names}")
    result = partial_dependence(
        estimator,
        features.values,
        [features.names.index(name)],
        grid_resolution=grid_resolution,
        kind="average",
        method="brute",
    )
    return PartialDependence(name, np.asarray(result["grid_values"][0]), result["average"][0])
