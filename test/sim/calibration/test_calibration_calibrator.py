"""The trained model: predictions in SI, a save/load round trip, and refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dragline_sim.calibration import (
    FEATURE_NAMES,
    CalibrationDataError,
    CalibrationModelFileError,
    load_calibration_model,
    save_calibration_model,
)
from dragline_sim.calibration.calibrator import (
    LN_CANDIDATES,
    MODEL_FILE,
    RELATIVE_TARGETS,
    code_version,
)

PROPERTIES = {"youngs_modulus", "resilient_modulus", "poisson_ratio", "friction_coefficient"}


def _properties(dataset, rows):
    return {p: dataset.column(p)[rows] for p in PROPERTIES}


def test_predictions_are_si_and_follow_the_known_map(small_training, synthetic_dataset):
    model = small_training.model
    test = small_training.test_index
    predicted = model.predict(_properties(synthetic_dataset, test))
    assert set(predicted) == {
        "effective_modulus",
        "friction",
        "stiffness_ratio",
        "rolling_friction",
    }
    # the synthetic data have no rolling resistance: mu_r is fixed at 0, not learnt
    assert model.fixed == {"rolling_friction": 0.0}
    np.testing.assert_array_equal(predicted["rolling_friction"], 0.0)
    actual = synthetic_dataset.effective_modulus[test]
    assert np.sqrt(np.mean((predicted["effective_modulus"] - actual) ** 2)) < 0.3e9  # Pa
    for target in ("friction", "stiffness_ratio"):
        error = predicted[target] - synthetic_dataset.column(target)[test]
        assert np.sqrt(np.mean(error**2)) < 0.1, target


def test_scalar_properties_give_floats(small_training):
    out = small_training.model.predict(
        {
            "youngs_modulus": 0.28e9,
            "resilient_modulus": 0.235e9,
            "poisson_ratio": 0.36,
            "friction_coefficient": 0.45,
        }
    )
    assert all(isinstance(v, float) for v in out.values())
    assert 6e9 < out["effective_modulus"] < 9e9  # mu_f 0.45 is past the map's step at 0.37


def test_save_load_round_trip_gives_identical_predictions(
    small_training, synthetic_dataset, tmp_path
):
    model = small_training.model
    path = save_calibration_model(model, tmp_path / "model")
    loaded = load_calibration_model(tmp_path / "model")
    properties = _properties(synthetic_dataset, np.arange(synthetic_dataset.rows))
    for ours, theirs in (
        (model.predict(properties), loaded.predict(properties)),
        (model.predict_polynomial(properties), loaded.predict_polynomial(properties)),
    ):
        for target in ours:
            np.testing.assert_array_equal(ours[target], theirs[target])
    record = json.loads(path.read_text())
    assert record["feature_names"] == list(FEATURE_NAMES)
    assert record["dataset"]["rows"] == 300 and len(record["dataset"]["sha256"]) == 64
    assert record["code_version"] == "test"
    assert record["targets"]["effective_modulus"]["unit"] == "Pa"
    assert record["targets"]["effective_modulus"]["model_unit"] == "GPa"
    assert set(record["targets"]["friction"]["test"]) == {"xgboost", "polynomial"}
    assert sorted(p.name for p in path.parent.iterdir()) == sorted(
        [MODEL_FILE] + [f"{t}.xgboost.json" for t in model.xgboost]
    )
    assert loaded.fixed == model.fixed
    # the scale of each target's trees (mu: chosen by CV; E*: ln) is recorded and read back
    fits = small_training.fits
    chosen = {t for t, f in fits.items() if f.xgboost.log_target}
    assert loaded.log_targets == model.log_targets == chosen
    for target, fit in fits.items():
        entry = record["targets"][target]
        assert entry["xgboost_learns"] == ("ln" if target in chosen else "value")
        by_scale = fit.xgboost.cv_rmse_by_scale
        assert set(by_scale) == ({"value", "ln"} if target in LN_CANDIDATES else set())
        if by_scale:  # the lower CV RMSE won, recorded in SI
            assert fit.xgboost.cv_rmse == min(by_scale.values())
            scale = 1e9 if target == "effective_modulus" else 1.0
            assert entry["cv_rmse_by_scale"]["ln"] == pytest.approx(by_scale["ln"] * scale)
        # E*: learnt on ln and searched for the lowest RMSE of ln, recorded as such
        assert fit.xgboost.scored_on_ln is (target in RELATIVE_TARGETS)
        if target in RELATIVE_TARGETS:
            assert entry["xgboost_learns"] == "ln" and entry["cv_scored_on"] == "ln"
            assert entry["cv_rmse_ln"] == fit.xgboost.cv_rmse and "cv_rmse" not in entry
    # a file without the record reads as the value
    entry = record["targets"]["friction"]
    entry["xgboost_learns"] = "ln"
    path.write_text(json.dumps(record))
    assert "friction" in load_calibration_model(tmp_path / "model").log_targets
    del entry["xgboost_learns"]
    path.write_text(json.dumps(record))
    assert "friction" not in load_calibration_model(tmp_path / "model").log_targets
    record["targets"]["friction"]["xgboost_learns"] = "sqrt"
    path.write_text(json.dumps(record))
    with pytest.raises(CalibrationModelFileError, match="'friction' cannot be loaded.*sqrt"):
        load_calibration_model(tmp_path / "model")


def test_a_varying_rolling_friction_is_learnt_as_a_fourth_target(rolling_training):
    """mu_r (beyond the thesis) gets its own regressor when the tests varied it; here it is a
    steep function of mu_f that the fitted model follows on held-out rows."""
    training, columns = rolling_training
    assert "rolling_friction" in training.model.xgboost and not training.model.fixed
    test = training.test_index
    predicted = training.model.predict({p: columns[p][test] for p in PROPERTIES})
    error = predicted["rolling_friction"] - columns["rolling_friction"][test]
    assert np.sqrt(np.mean(error**2)) < 0.15


def test_load_refuses_missing_or_foreign_folders(small_training, tmp_path):
    with pytest.raises(CalibrationModelFileError, match="no calibration model"):
        load_calibration_model(tmp_path / "empty")
    path = save_calibration_model(small_training.model, tmp_path / "m")
    (tmp_path / "m" / "friction.xgboost.json").unlink()
    with pytest.raises(CalibrationModelFileError, match="'friction' cannot be loaded"):
        load_calibration_model(tmp_path / "m")
    record = json.loads(path.read_text())
    path.write_text(json.dumps(record | {"format_version": 99}))
    with pytest.raises(CalibrationModelFileError, match="v99"):
        load_calibration_model(tmp_path / "m")


def test_a_target_outside_the_training_data_is_named(small_training, tmp_path):
    """The synthetic rows (conftest) have E_ym 0.15-0.40 GPa and E_rm 0.75-0.95 of it."""
    model = small_training.model
    inside = {
        "youngs_modulus": 0.28e9,
        "resilient_modulus": 0.24e9,
        "poisson_ratio": 0.36,
        "friction_coefficient": 0.4,
    }
    assert model.outside_training(inside) == []
    # E_rm above E_ym, as in none of the rows; and E_ym beyond the largest
    reasons = model.outside_training(inside | {"youngs_modulus": 0.5e9, "resilient_modulus": 0.6e9})
    assert len(reasons) == 3, reasons
    assert reasons[0].startswith("youngs_modulus = 5e+08 is outside the training data's 1.5")
    assert any(r.startswith("resilient_modulus / youngs_modulus = 1.2 is outside") for r in reasons)
    save_calibration_model(model, tmp_path / "m")  # the ranges travel with the model
    loaded = load_calibration_model(tmp_path / "m")
    wide = inside | {"poisson_ratio": 0.9}
    assert loaded.outside_training(wide) == model.outside_training(wide)
    assert len(model.outside_training(wide)) == 1


def test_missing_property_is_named(small_training):
    with pytest.raises(CalibrationDataError, match="resilient_modulus"):
        small_training.model.predict(
            {"youngs_modulus": 1e8, "poisson_ratio": 0.3, "friction_coefficient": 0.3}
        )


def test_code_version_names_the_package_version():
    assert code_version().startswith("0.1.0")
