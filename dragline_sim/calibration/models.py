"""The two regressors of thesis 3.2.4 for one target: tuned XGBoost and the polynomial baseline.

* XGBoost (:func:`tune_xgboost`): ``xgboost.XGBRegressor`` tuned by a cross-validated random
  search (sklearn ``RandomizedSearchCV``; the thesis: 200 combinations, ten folds) over the seven
  hyper-parameters of Table 3.1, drawn from R caret's ``xgbTree`` ranges
  (:data:`~dragline_sim.calibration.reference.CARET_XGBTREE_RANGES`, which hold every value of
  Appendix A). The best combination is refitted on all training rows. With ``log_target`` the
  trees learn the logarithm of a positive target (sklearn ``TransformedTargetRegressor``); the
  search still scores, and the estimator still predicts, the target itself, unless
  ``score_on_ln`` asks for the RMSE of the logarithm (a relative error) as the search's score.
* Polynomial regression (:func:`fit_polynomial`), eqs. 3.30-3.31: a model linear in the feature
  set, ``w^T x + b``, whose features already hold the squares and the product term (Table 3.2 has
  one weight per feature and an intercept, no further powers), fitted for the least-squares loss
  of eq. 3.30. The thesis minimised it by stochastic gradient descent (eq. 3.31); ordinary least
  squares reaches that loss's minimum directly.

The search is resumable: with a ``checkpoint`` folder, each combination's cross-validated
RMSE is appended to a JSON Lines file named by the target and a digest of everything that
decides the score (rows, targets, groups, settings, XGBoost version), so a search that was
killed goes on from its last scored combination and ends with the combination that an
uninterrupted search (sklearn ``RandomizedSearchCV``, same draws and folds) picks.

Rows are split 80/20 (:func:`train_test_indices`) by groups (:func:`duplicate_groups`): rows with
identical predictors, or with identical micro-parameters (the three confining pressures of one
triaxial point), stay on one side of every split and every fold, so neither a duplicated test nor
a sibling test of the same specimen leaks into training.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType

import numpy as np
from scipy import stats
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from sklearn.base import clone
from sklearn.compose import TransformedTargetRegressor
from sklearn.linear_model import LinearRegression
from sklearn.model_selection import (
    GroupKFold,
    GroupShuffleSplit,
    ParameterSampler,
    cross_val_score,
)
from tqdm import tqdm
from xgboost import XGBRegressor

from dragline_sim.calibration.errors import CalibrationDataError
from dragline_sim.calibration.reference import CARET_XGBTREE_RANGES
from dragline_sim.files import append_json_line, read_json_lines, write_text

__all__ = [
    "THESIS_TO_SKLEARN",
    "PolynomialModel",
    "SearchRecord",
    "SearchSettings",
    "TargetFit",
    "TargetMetrics",
    "TunedXGBoost",
    "duplicate_groups",
    "fit_polynomial",
    "fit_target",
    "log_target_regressor",
    "make_xgboost",
    "r2_score",
    "rmse",
    "score",
    "search_space",
    "train_test_indices",
    "tune_xgboost",
]

# Table 3.1's (R) names -> XGBRegressor's.
THESIS_TO_SKLEARN = MappingProxyType(
    {
        "eta": "learning_rate",
        "max_depth": "max_depth",
        "gamma": "gamma",
        "colsample_bytree": "colsample_bytree",
        "min_child_weight": "min_child_weight",
        "subsample": "subsample",
        "nrounds": "n_estimators",
    }
)
_INTEGER = {"max_depth", "min_child_weight", "nrounds"}


@dataclass(frozen=True)
class SearchSettings:
    """How the XGBoost hyper-parameters are searched and the rows split.

    Attributes:
        n_iter: combinations drawn (thesis: 200).
        cv_folds: folds of the cross-validation that scores each combination (thesis: 10).
        test_fraction: share of rows held out for evaluation (thesis: 0.2).
        seed: seeds the split, the folds, the draws and XGBoost's row/column sampling.
        n_jobs: threads of each XGBoost fit.
        search_jobs: processes that score one combination's folds side by side (joblib).
        ranges: (low, high) per Table 3.1 name; integers inclusive.
    """

    n_iter: int = 200
    cv_folds: int = 10
    test_fraction: float = 0.2
    seed: int = 0
    n_jobs: int = 1
    search_jobs: int = 1
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=lambda: CARET_XGBTREE_RANGES)

    def __post_init__(self) -> None:
        if self.n_iter < 1 or self.cv_folds < 2 or self.n_jobs < 1 or self.search_jobs < 1:
            raise CalibrationDataError(
                "need n_iter >= 1, cv_folds >= 2, n_jobs >= 1, search_jobs >= 1; got "
                f"{self.n_iter}, {self.cv_folds}, {self.n_jobs}, {self.search_jobs}"
            )
        if not 0.0 < self.test_fraction < 1.0:
            raise CalibrationDataError(f"test_fraction must be in (0, 1), got {self.test_fraction}")
        unknown = set(self.ranges) ^ set(THESIS_TO_SKLEARN)
        if unknown:
            raise CalibrationDataError(
                f"ranges must name exactly {sorted(THESIS_TO_SKLEARN)}; differs in {unknown}"
            )


@dataclass(frozen=True)
class TargetMetrics:
    """Held-out scores: ``rmse`` in the target's model unit, ``r2`` (NaN for a constant target)."""

    rmse: float
    r2: float
    n: int


@dataclass(frozen=True)
class PolynomialModel:
    """``y = intercept + features @ coefficients`` (eq. 3.30's ``w^T x + b``)."""

    intercept: float
    coefficients: tuple[float, ...]

    def predict(self, features: np.ndarray) -> np.ndarray:
        return np.asarray(features, dtype=np.float64) @ np.asarray(self.coefficients) + (
            self.intercept
        )


@dataclass(frozen=True)
class TunedXGBoost:
    """The refitted best regressor, its Table 3.1 parameters and its mean cross-validated RMSE.

    ``estimator`` predicts the target (for a log target, a ``TransformedTargetRegressor``
    around the trees); ``log_target``: whether the trees learnt ln(target);
    ``cv_rmse_by_scale``: where both scales were searched (:func:`fit_target`'s
    ``choose_scale``), the best mean CV RMSE of each (``"value"``, ``"ln"``);
    ``scored_on_ln``: the search scored the RMSE of ln(target), and ``cv_rmse`` is that
    (dimensionless), not an RMSE of the target.
    """

    estimator: XGBRegressor | TransformedTargetRegressor
    params: Mapping[str, float]
    cv_rmse: float
    log_target: bool = False
    cv_rmse_by_scale: Mapping[str, float] = field(default_factory=dict)
    scored_on_ln: bool = False

    @property
    def regressor(self) -> XGBRegressor:
        """The fitted trees (they predict ln(target) when ``log_target``)."""
        if isinstance(self.estimator, TransformedTargetRegressor):
            return self.estimator.regressor_
        return self.estimator


@dataclass(frozen=True)
class TargetFit:
    """Both regressors of one target, with their held-out predictions and scores.

    Attributes:
        xgboost: the tuned regressor, fitted on the training rows.
        polynomial: the baseline, fitted on the same rows.
        test_index: rows of the feature matrix held out.
        actual, xgboost_predicted, polynomial_predicted: target and predictions on those rows.
        xgboost_metrics, polynomial_metrics: held-out RMSE and R^2.
    """

    xgboost: TunedXGBoost
    polynomial: PolynomialModel
    test_index: np.ndarray
    actual: np.ndarray
    xgboost_predicted: np.ndarray
    polynomial_predicted: np.ndarray
    xgboost_metrics: TargetMetrics
    polynomial_metrics: TargetMetrics


def rmse(actual: np.ndarray, predicted: np.ndarray) -> float:
    """Root-mean-square error."""
    d = np.asarray(predicted, dtype=np.float64) - np.asarray(actual, dtype=np.float64)
    return float(np.sqrt(np.mean(d**2)))


def r2_score(actual: np.ndarray, predicted: np.ndarray) -> float:
    """Coefficient of determination ``1 - SS_res / SS_tot``; NaN when ``actual`` is constant."""
    y = np.asarray(actual, dtype=np.float64)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    if ss_tot == 0.0:
        return float("nan")
    return 1.0 - float(np.sum((y - np.asarray(predicted, dtype=np.float64)) ** 2)) / ss_tot


def score(actual: np.ndarray, predicted: np.ndarray) -> TargetMetrics:
    return TargetMetrics(rmse(actual, predicted), r2_score(actual, predicted), int(len(actual)))


def duplicate_groups(features: np.ndarray, targets: np.ndarray | None = None) -> np.ndarray:
    """One group id per row, shape (n,), int: rows share one when their features (n, m) are
    identical or, if given, their targets (n,) or (n, t) are (the tests of one triaxial point
    share their micro-parameters), and transitively so (connected components)."""
    _, by_features = np.unique(np.asarray(features), axis=0, return_inverse=True)
    by_features = by_features.reshape(-1)
    if targets is None:
        return by_features
    t = np.asarray(targets, dtype=np.float64).reshape(len(by_features), -1)
    _, by_targets = np.unique(t, axis=0, return_inverse=True)
    n = len(by_features)
    offset = int(by_features.max()) + 1 if n else 0
    # bipartite graph: feature-group nodes and target-group nodes, one edge per row
    edges = coo_matrix(
        (np.ones(n), (by_features, offset + by_targets.reshape(-1))),
        shape=(offset + int(by_targets.max(initial=-1)) + 1,) * 2,
    )
    _, component = connected_components(edges, directed=False)
    _, groups = np.unique(component[by_features], return_inverse=True)
    return groups.reshape(-1)


def train_test_indices(
    groups: np.ndarray, test_fraction: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Sorted (train, test) row indices; ``test_fraction`` of the groups go to test."""
    splitter = GroupShuffleSplit(n_splits=1, test_size=test_fraction, random_state=seed)
    train, test = next(splitter.split(np.zeros(len(groups)), groups=groups))
    return np.sort(train), np.sort(test)


def search_space(ranges: Mapping[str, tuple[float, float]]) -> dict:
    """scipy distributions per XGBRegressor parameter: uniform, or integers inclusive."""
    space = {}
    for name, (low, high) in ranges.items():
        if name in _INTEGER:
            space[THESIS_TO_SKLEARN[name]] = stats.randint(int(low), int(high) + 1)
        else:
            space[THESIS_TO_SKLEARN[name]] = stats.uniform(low, high - low)
    return space


def make_xgboost(settings: SearchSettings, **params) -> XGBRegressor:
    """An unfitted squared-error XGBRegressor with the settings' threads and seed."""
    return XGBRegressor(
        objective="reg:squarederror",
        tree_method="hist",
        n_jobs=settings.n_jobs,
        random_state=settings.seed,
        verbosity=0,
        **params,
    )


def log_target_regressor(regressor) -> TransformedTargetRegressor:
    """``regressor`` fitted to ln(y), predicting exp of its output."""
    return TransformedTargetRegressor(
        regressor=regressor, func=np.log, inverse_func=np.exp, check_inverse=False
    )


def tune_xgboost(
    features: np.ndarray,
    target: np.ndarray,
    settings: SearchSettings,
    groups: np.ndarray,
    log_target: bool = False,
    checkpoint: str | Path | None = None,
    progress: bool = False,
    label: str = "target",
    score_on_ln: bool = False,
) -> TunedXGBoost:
    """Random search with grouped k-fold CV scored by RMSE; the best is refitted on all rows.

    The combinations are sklearn ``ParameterSampler``'s draws and the folds ``GroupKFold``'s,
    as ``RandomizedSearchCV`` draws and splits them; the first combination of lowest mean
    RMSE wins, as there.

    Args:
        features, target: training rows, shapes (n, m) and (n,).
        settings: draws, folds, seed and threads (:class:`SearchSettings`).
        groups: rows that stay in one fold, shape (n,).
        log_target: the trees learn ln(target) (every value must be > 0); RMSE is still
            scored on the target.
        checkpoint: a folder for the resumable search record (see the module docstring);
            ``None`` keeps nothing.
        progress: a progress bar over the combinations.
        label: names the search in the bar and the record's file name.
        score_on_ln: with ``log_target``, score each combination by the RMSE of ln(target)
            (the trees' own scale: a relative error) instead of the RMSE of the target.

    A constant target (the thesis's k* = 1) needs no search: one tree gives back the constant.
    """
    x, y = np.asarray(features, dtype=np.float64), np.asarray(target, dtype=np.float64)
    if np.ptp(y) == 0.0:
        return TunedXGBoost(make_xgboost(settings, n_estimators=1).fit(x, y), {}, 0.0)
    if log_target and not np.all(y > 0):
        raise CalibrationDataError("a log target needs every value > 0")
    if score_on_ln and not log_target:
        raise CalibrationDataError("score_on_ln scores the trees' ln scale: it needs log_target")
    if len(np.unique(groups)) < settings.cv_folds:
        raise CalibrationDataError(
            f"{len(np.unique(groups))} distinct training rows cannot make {settings.cv_folds} "
            "folds: lower cv_folds or add rows"
        )
    # scored on ln, the search is a plain one on ln(y) and only the best is wrapped to
    # predict y; scored on the value, every candidate is wrapped
    wrap_candidates = log_target and not score_on_ln
    prefix = "regressor__" if wrap_candidates else ""
    base = make_xgboost(settings)
    base = log_target_regressor(base) if wrap_candidates else base
    y_searched = np.log(y) if score_on_ln else y
    space = {prefix + k: v for k, v in search_space(settings.ranges).items()}
    candidates = [
        {k: _plain(v) for k, v in c.items()}
        for c in ParameterSampler(space, n_iter=settings.n_iter, random_state=settings.seed)
    ]
    cv = GroupKFold(n_splits=settings.cv_folds, shuffle=True, random_state=settings.seed)
    record = None
    if checkpoint is not None:
        key = _search_key(x, y, groups, settings, log_target, score_on_ln)
        record = SearchRecord.open(checkpoint, label, key)
    scores = record.scores if record else {}
    bar = tqdm(
        total=len(candidates), initial=len(scores), desc=f"search {label}", unit="draw",
        disable=not progress,
    )  # fmt: skip
    with bar:
        for i, params in enumerate(candidates):
            if i in scores:
                if scores[i][0] != params:
                    raise CalibrationDataError(
                        f"{record.path}: combination {i} was {scores[i][0]}, this search draws "
                        f"{params}; move the file away to start afresh"
                    )
                continue
            fold_scores = cross_val_score(
                clone(base).set_params(**params), x, y_searched, groups=groups, cv=cv,
                scoring="neg_root_mean_squared_error", n_jobs=settings.search_jobs,
            )  # fmt: skip
            scores[i] = (params, float(-np.mean(fold_scores)))
            if record:
                record.append(i, params, scores[i][1])
            bar.update()
    mean_rmse = np.array([scores[i][1] for i in range(len(candidates))])
    if not np.any(np.isfinite(mean_rmse)):
        raise CalibrationDataError(f"search {label}: no combination gave a finite RMSE")
    best_index = int(np.nanargmin(mean_rmse))
    best = candidates[best_index]
    estimator = clone(base).set_params(**best)
    estimator = (log_target_regressor(estimator) if score_on_ln else estimator).fit(x, y)
    sklearn_to_thesis = {v: k for k, v in THESIS_TO_SKLEARN.items()}
    params = {
        sklearn_to_thesis[k.removeprefix(prefix)]: (
            int(v) if sklearn_to_thesis[k.removeprefix(prefix)] in _INTEGER else float(v)
        )
        for k, v in best.items()
    }
    return TunedXGBoost(
        estimator, params, float(mean_rmse[best_index]), log_target, scored_on_ln=score_on_ln
    )


def _plain(value):
    """A drawn hyper-parameter as a JSON-exact Python number (numpy scalars round-trip)."""
    return int(value) if isinstance(value, (int, np.integer)) else float(value)


def _search_key(
    x, y, groups, settings: SearchSettings, log_target: bool, score_on_ln: bool = False
) -> str:
    """SHA-256 of all that decides a search's scores (not its threads or processes)."""
    import xgboost

    digest = hashlib.sha256()
    for array in (x, y, np.asarray(groups, dtype=np.int64)):
        a = np.ascontiguousarray(array)
        digest.update(str(a.shape).encode() + a.tobytes())
    digest.update(
        json.dumps(
            {
                "n_iter": settings.n_iter,
                "cv_folds": settings.cv_folds,
                "seed": settings.seed,
                "ranges": {k: list(v) for k, v in sorted(settings.ranges.items())},
                "log_target": log_target,
                **({"scored_on": "ln"} if score_on_ln else {}),  # earlier keys unchanged
                "xgboost": xgboost.__version__,
            },
            sort_keys=True,
        ).encode()
    )
    return digest.hexdigest()


@dataclass
class SearchRecord:
    """The JSON Lines record of one search: a header line with its key, then one line per
    scored combination (``{"combination": i, "params": {...}, "cv_rmse": ...}``).

    A line cut short by a kill is dropped on reading (the combination is scored again);
    any other malformed line is an error, so a damaged record is not silently re-run.
    """

    path: Path
    scores: dict[int, tuple[dict, float]]

    @classmethod
    def open(cls, folder: str | Path, label: str, key: str) -> SearchRecord:
        path = Path(folder) / f"search-{label}-{key[:16]}.jsonl"
        path.parent.mkdir(parents=True, exist_ok=True)
        scores: dict[int, tuple[dict, float]] = {}
        if not path.exists() or path.stat().st_size == 0:
            write_text(path, json.dumps({"key": key}) + "\n")
            return cls(path, scores)
        data = path.read_bytes()
        try:
            entries, sound, _torn = read_json_lines(data)
            if sound < len(data):  # a last line cut short by a kill: only those bytes go
                with path.open("r+b") as f:
                    f.truncate(sound)
            elif not data.endswith(b"\n"):  # a whole last record that lost its newline
                with path.open("ab") as f:
                    f.write(b"\n")
            header = entries[0]
            if header.get("key") != key:
                raise ValueError(f"its key {header.get('key')!r} is not this search's")
            for entry in entries[1:]:
                scores[int(entry["combination"])] = (dict(entry["params"]), float(entry["cv_rmse"]))
        except (IndexError, KeyError, TypeError, ValueError) as err:
            raise CalibrationDataError(
                f"search record {path} is damaged ({err}); move it away to search afresh"
            ) from err
        return cls(path, scores)

    def append(self, combination: int, params: dict, cv_rmse: float) -> None:
        line = {"combination": combination, "params": params, "cv_rmse": cv_rmse}
        with self.path.open("a") as f:
            append_json_line(f, line)


def fit_polynomial(features: np.ndarray, target: np.ndarray) -> PolynomialModel:
    """Least-squares fit of eq. 3.30 (sklearn ``LinearRegression``, with intercept)."""
    fitted = LinearRegression().fit(np.asarray(features, dtype=np.float64), target)
    return PolynomialModel(float(fitted.intercept_), tuple(float(c) for c in fitted.coef_))


def fit_target(
    features: np.ndarray,
    target: np.ndarray,
    train: np.ndarray,
    test: np.ndarray,
    settings: SearchSettings,
    groups: np.ndarray | None = None,
    log_target: bool = False,
    checkpoint: str | Path | None = None,
    progress: bool = False,
    label: str = "target",
    choose_scale: bool = False,
    score_on_ln: bool = False,
) -> TargetFit:
    """Tune and fit both regressors on ``train`` rows and score them on ``test`` rows
    (``log_target``, ``checkpoint``, ``progress``, ``label``: :func:`tune_xgboost`; the
    polynomial baseline is eq. 3.30 on the target itself).

    ``choose_scale``: search XGBoost on the target and on ln(target) and keep the one of lower
    mean cross-validated RMSE on the training rows (the held-out rows play no part); the
    ln search's record is labelled ``<label>.ln``. ``log_target`` is then ignored.

    ``score_on_ln``: XGBoost learns ln(target) and its search scores the RMSE of ln (a
    relative error); the record is labelled ``<label>.ln_scored``. The held-out metrics stay
    on the target, as for the other options."""
    x, y = np.asarray(features, dtype=np.float64), np.asarray(target, dtype=np.float64)
    if x.ndim != 2 or y.shape != (x.shape[0],):
        raise CalibrationDataError(f"features {x.shape} and target {y.shape} do not match")
    groups = duplicate_groups(x) if groups is None else groups
    if score_on_ln and choose_scale:
        raise CalibrationDataError("give choose_scale or score_on_ln, not both")

    def search(log: bool, name: str) -> TunedXGBoost:
        return tune_xgboost(
            x[train], y[train], settings, groups[train], log, checkpoint, progress, name
        )

    if score_on_ln:
        tuned = tune_xgboost(
            x[train], y[train], settings, groups[train], True, checkpoint, progress,
            f"{label}.ln_scored", score_on_ln=True,
        )  # fmt: skip
    elif choose_scale:
        searches = {"value": search(False, label), "ln": search(True, f"{label}.ln")}
        by_scale = {scale: t.cv_rmse for scale, t in searches.items()}
        tuned = replace(min(searches.values(), key=lambda t: t.cv_rmse), cv_rmse_by_scale=by_scale)
    else:
        tuned = search(log_target, label)
    polynomial = fit_polynomial(x[train], y[train])
    xgb_predicted = tuned.estimator.predict(x[test]).astype(np.float64)
    poly_predicted = polynomial.predict(x[test])
    return TargetFit(
        xgboost=tuned,
        polynomial=polynomial,
        test_index=np.asarray(test),
        actual=y[test],
        xgboost_predicted=xgb_predicted,
        polynomial_predicted=poly_predicted,
        xgboost_metrics=score(y[test], xgb_predicted),
        polynomial_metrics=score(y[test], poly_predicted),
    )
