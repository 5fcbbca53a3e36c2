"""Per-target regressors: metrics by hand, the polynomial baseline, XGBoost against it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SMALL_SEARCH
from sklearn.model_selection import GroupKFold, RandomizedSearchCV

from dragline_sim.calibration import CalibrationDataError, SearchSettings
from dragline_sim.calibration.models import (
    SearchRecord,
    duplicate_groups,
    fit_polynomial,
    fit_target,
    make_xgboost,
    r2_score,
    rmse,
    search_space,
    train_test_indices,
    tune_xgboost,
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


def test_the_tests_of_one_triaxial_point_stay_on_one_side_of_the_split():
    rng = np.random.default_rng(1)
    params = np.repeat(rng.uniform(size=(40, 4)), 3, axis=0)  # 40 points, three pressures each
    x = rng.normal(size=(120, 3))  # every test's properties differ
    x[5] = x[100]  # and one test duplicates another point's: the two points join one group
    groups = duplicate_groups(x, params)
    assert groups.max() + 1 == 39
    assert len(set(groups[[3, 4, 5, 99, 100, 101]])) == 1
    train, test = train_test_indices(groups, 0.2, seed=0)
    train_points = {tuple(p) for p in params[train]}
    assert not any(tuple(p) in train_points for p in params[test])


def test_a_log_target_halves_the_relative_error_over_three_decades():
    """y = 10^(3 u) (log-uniform, as the sweep samples E*): trees on y itself are coarse at
    the soft end, where squared errors are small; trees on ln y are not. The search scores
    RMSE on y either way, and both estimators predict y."""
    rng = np.random.default_rng(3)
    x = rng.uniform(size=(400, 2))
    y = 10.0 ** (3.0 * x[:, 0]) * (1.0 + 0.2 * x[:, 1])
    train, test = np.arange(300), np.arange(300, 400)
    errors, cv = {}, {}
    for log in (False, True):
        fit = fit_target(x, y, train, test, SMALL_SEARCH, log_target=log)
        cv[log] = fit.xgboost.cv_rmse
        assert fit.xgboost.log_target is log
        assert fit.xgboost.estimator.predict(x[test]) == pytest.approx(fit.xgboost_predicted)
        errors[log] = np.median(np.abs(fit.xgboost_predicted / y[test] - 1.0))
        if log:  # the trees themselves learnt ln y
            np.testing.assert_allclose(
                np.exp(fit.xgboost.regressor.predict(x[test])), fit.xgboost_predicted, rtol=1e-5
            )
    assert errors[True] < 0.5 * errors[False], errors
    # choose_scale runs both searches and keeps the lower CV RMSE (not the held-out rows')
    chosen = fit_target(x, y, train, test, SMALL_SEARCH, choose_scale=True)
    by_scale = chosen.xgboost.cv_rmse_by_scale
    assert by_scale == pytest.approx({"value": cv[False], "ln": cv[True]}, rel=1e-12)
    assert chosen.xgboost.log_target is (cv[True] < cv[False])
    assert chosen.xgboost.cv_rmse == min(cv.values())
    with pytest.raises(CalibrationDataError, match="> 0"):
        fit_target(x, y - 2.0, train, test, SMALL_SEARCH, log_target=True)


def test_a_search_scored_on_ln_is_a_plain_search_on_ln_y():
    """score_on_ln: the CV score is the RMSE of ln y (a relative error), the winner is the
    combination a plain search on ln y picks, and the estimator still predicts y. The
    reference is the plain search run by hand on ln y, so this checks the wiring (log, score,
    wrap); the plain search's picks are checked against sklearn's RandomizedSearchCV in
    test_the_search_picks_what_randomized_search_cv_picks. On y = 10^(3 u) its
    relative error is no worse than the value-scored log fit's."""
    rng = np.random.default_rng(5)
    x = rng.uniform(size=(300, 2))
    y = 10.0 ** (3.0 * x[:, 0]) * (1.0 + 0.2 * x[:, 1])
    train, test = np.arange(240), np.arange(240, 300)
    groups = np.arange(300)
    relative = fit_target(x, y, train, test, SMALL_SEARCH, groups, score_on_ln=True)
    assert relative.xgboost.scored_on_ln and relative.xgboost.log_target
    plain = tune_xgboost(x[train], np.log(y[train]), SMALL_SEARCH, groups[train])
    assert relative.xgboost.params == plain.params
    assert relative.xgboost.cv_rmse == pytest.approx(plain.cv_rmse, rel=1e-12)
    np.testing.assert_allclose(
        relative.xgboost_predicted, np.exp(plain.estimator.predict(x[test])), rtol=1e-5
    )
    on_value = fit_target(x, y, train, test, SMALL_SEARCH, groups, log_target=True)
    assert not on_value.xgboost.scored_on_ln

    def median_relative(fit):
        return np.median(np.abs(fit.xgboost_predicted / y[test] - 1.0))

    assert median_relative(relative) <= 1.05 * median_relative(on_value)
    with pytest.raises(CalibrationDataError, match="needs log_target"):
        tune_xgboost(x, y, SMALL_SEARCH, groups, score_on_ln=True)
    with pytest.raises(CalibrationDataError, match="not both"):
        fit_target(x, y, train, test, SMALL_SEARCH, groups, choose_scale=True, score_on_ln=True)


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


def _search_rows(rows: int = 90):
    rng = np.random.default_rng(3)
    x = rng.uniform(size=(rows, 3))
    y = np.exp(2.0 * x[:, 0]) + np.sin(6.0 * x[:, 1]) + 0.05 * rng.normal(size=rows)
    return x, y, np.arange(rows) // 3  # three rows per group, like a triaxial point


def test_the_search_picks_what_randomized_search_cv_picks():
    """Reference: sklearn's RandomizedSearchCV over the same space, folds and seed."""
    x, y, groups = _search_rows()
    ours = tune_xgboost(x, y, SMALL_SEARCH, groups)
    reference = RandomizedSearchCV(
        make_xgboost(SMALL_SEARCH),
        search_space(SMALL_SEARCH.ranges),
        n_iter=SMALL_SEARCH.n_iter,
        scoring="neg_root_mean_squared_error",
        cv=GroupKFold(n_splits=SMALL_SEARCH.cv_folds, shuffle=True, random_state=SMALL_SEARCH.seed),
        random_state=SMALL_SEARCH.seed,
    ).fit(x, y, groups=groups)
    assert ours.cv_rmse == pytest.approx(-reference.best_score_, rel=1e-12)
    best = reference.best_params_
    assert ours.params["nrounds"] == best["n_estimators"]
    assert ours.params["eta"] == pytest.approx(best["learning_rate"], rel=1e-15)
    np.testing.assert_allclose(ours.estimator.predict(x), reference.predict(x), rtol=1e-6)


def test_a_killed_search_resumes_from_its_record_and_ends_the_same(tmp_path):
    x, y, groups = _search_rows()
    whole = tune_xgboost(x, y, SMALL_SEARCH, groups, checkpoint=tmp_path / "a", label="y")
    (record,) = (tmp_path / "a").glob("search-y-*.jsonl")
    lines = record.read_text().splitlines(keepends=True)
    assert len(lines) == 1 + SMALL_SEARCH.n_iter
    # a kill after two scored draws, in the middle of writing the third
    cut = tmp_path / "b"
    cut.mkdir()
    (cut / record.name).write_text("".join(lines[:3]) + lines[3][:20])
    resumed_record = SearchRecord.open(cut, "y", lines[0].split('"')[3])
    assert sorted(resumed_record.scores) == [0, 1]
    resumed = tune_xgboost(x, y, SMALL_SEARCH, groups, checkpoint=cut, label="y")
    assert resumed.params == whole.params and resumed.cv_rmse == whole.cv_rmse
    assert (cut / record.name).read_text() == record.read_text()
    # a finished record: nothing is scored again, the recorded scores decide
    entries = [json.loads(line) for line in lines[1:]]
    for e in entries:
        e["cv_rmse"] = 1e6 + (e["combination"] - 3) ** 2  # draw 3 is made the best
    (cut / record.name).write_text(lines[0] + "".join(json.dumps(e) + "\n" for e in entries))
    again = tune_xgboost(x, y, SMALL_SEARCH, groups, checkpoint=cut, label="y")
    assert again.cv_rmse == 1e6
    assert again.params["eta"] == entries[3]["params"]["learning_rate"]


def test_a_damaged_or_foreign_search_record_is_refused(tmp_path):
    x, y, groups = _search_rows()
    tune_xgboost(x, y, SMALL_SEARCH, groups, checkpoint=tmp_path, label="y")
    (record,) = tmp_path.glob("search-y-*.jsonl")
    text = record.read_text()
    record.write_text(text.replace('"cv_rmse"', '"cv_rsme"', 1))
    with pytest.raises(CalibrationDataError, match="damaged"):
        tune_xgboost(x, y, SMALL_SEARCH, groups, checkpoint=tmp_path, label="y")
    assert record.read_text() == text.replace('"cv_rmse"', '"cv_rsme"', 1)  # kept as it was
    # other data make another key, hence another file: the old record is left alone
    tune_xgboost(x, y + 1.0, SMALL_SEARCH, groups, checkpoint=tmp_path, label="y")
    assert len(list(tmp_path.glob("search-y-*.jsonl"))) == 2
    with pytest.raises(CalibrationDataError, match="search_jobs"):
        SearchSettings(search_jobs=0)
