"""The formation round trip (thesis 3.2.5): Table 3.4's error formula, and the refinement that
closes the gap in the simulator.

References: Table 3.4's own rows (measured, simulated, % error), and a closed-form simulator
whose exact inverse is known, against which a deliberately biased "model" is refined.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from dragline_sim.calibration import roundtrip
from dragline_sim.calibration.errors import CalibrationDataError

RANGAL = {
    "youngs_modulus": 0.280e9,
    "resilient_modulus": 0.235e9,
    "poisson_ratio": 0.36,
    "friction_coefficient": 0.87,
}


def test_the_error_formula_reproduces_table_3_4() -> None:
    thesis = {name: row[1] for name, row in roundtrip.TABLE_3_4.items()}
    simulated = {**RANGAL, **{k: v for k, v in thesis.items() if k != "shear_modulus"}}
    errors = roundtrip.property_errors_pct(RANGAL, simulated)
    assert errors["youngs_modulus"] == pytest.approx(8.21, abs=0.01)
    assert errors["poisson_ratio"] == pytest.approx(-19.4, abs=0.1)
    assert errors["friction_coefficient"] == pytest.approx(7.24, abs=0.4)  # 0.81 is rounded


def _simulator(parameters):
    """A closed-form 'triaxial test': E_ym = E*/100, E_rm = 0.8 E_ym, nu = 0.2 + 0.05 k*,
    mu_f = 0.45 + 0.2 mu_r + 0.01 mu."""
    youngs = parameters["effective_modulus"] / 100.0
    return {
        "youngs_modulus": youngs,
        "resilient_modulus": 0.8 * youngs,
        "poisson_ratio": 0.2 + 0.05 * parameters["stiffness_ratio"],
        "friction_coefficient": 0.45
        + 0.2 * parameters["rolling_friction"]
        + 0.01 * parameters["friction"],
    }


def _biased_model(properties):
    """The simulator's inverse, wrong by 40 % in E*, 30 % in k* and 25 % in mu_r."""
    return {
        "effective_modulus": 140.0 * properties["youngs_modulus"],
        "friction": 0.5,
        "stiffness_ratio": 1.3 * (properties["poisson_ratio"] - 0.2) / 0.05,
        "rolling_friction": 0.75 * (properties["friction_coefficient"] - 0.455) / 0.2,
    }


def test_model_refinement_closes_a_biased_models_gap_in_the_simulator() -> None:
    steps = roundtrip.round_trip(RANGAL, _biased_model, _simulator, refinements=4, method="model")
    first, last = steps[0], steps[-1]
    assert first.errors_pct["youngs_modulus"] == pytest.approx(-40.0, abs=1e-6)
    assert first.worst_error_pct > 20.0
    assert last.worst_error_pct < 1.0
    worst = [s.worst_error_pct for s in steps]
    assert worst == sorted(worst, reverse=True)  # each refinement gets closer
    assert roundtrip.best_step(steps) is last


def test_an_exact_model_needs_no_refinement() -> None:
    def exact(properties):
        return {
            "effective_modulus": 100.0 * properties["youngs_modulus"],
            "friction": 0.5,
            "stiffness_ratio": (properties["poisson_ratio"] - 0.2) / 0.05,
            "rolling_friction": (properties["friction_coefficient"] - 0.455) / 0.2,
        }

    steps = roundtrip.round_trip(RANGAL, exact, _simulator, refinements=0)
    assert len(steps) == 1 and steps[0].worst_error_pct < 1e-9


def test_a_correction_the_model_cannot_answer_is_halved() -> None:
    """A model that returns a negative modulus for Poisson's ratios above 0.4 (as a tree model
    can outside its data): the corrected query is pulled back until the prediction is valid."""

    def bounded(properties):
        out = _biased_model(properties)
        if properties["poisson_ratio"] > 0.4:
            out["effective_modulus"] = -1.0e9
        return out

    steps = roundtrip.round_trip(
        {**RANGAL, "poisson_ratio": 0.39}, bounded, _simulator, 3, method="model"
    )
    assert len(steps) == 4
    assert all(s.parameters["effective_modulus"] > 0 for s in steps)
    assert all(s.query["poisson_ratio"] <= 0.4 for s in steps)
    assert steps[-1].worst_error_pct < steps[0].worst_error_pct


def _dataset_samples(count: int = 60, seed: int = 3):
    """Triaxial 'points' of the closed-form simulator over the stage-one cube."""
    from dragline_sim.calibration.generate import STAGE_ONE, Box

    names = {"effective_modulus_pa": "effective_modulus"}
    points = Box(STAGE_ONE).sample(count, seed=seed)
    parameters = [{names.get(k, k): v for k, v in p.items()} for p in points]
    return [(p, _simulator(p)) for p in parameters]


def _curved_simulator(parameters):
    """Closed-form, nonlinear and coupled: E_ym = E*/100 (1 + 0.1 k*), nu rising and
    saturating in k* and falling with softness, mu_f saturating in mu_r and mu."""
    e_star, k = parameters["effective_modulus"], parameters["stiffness_ratio"]
    youngs = e_star / 100.0 * (1.0 + 0.1 * k)
    return {
        "youngs_modulus": youngs,
        "resilient_modulus": 0.8 * youngs,
        "poisson_ratio": 0.5 * k / (k + 3.0) + 0.03 * np.log10(e_star / 1e9),
        "friction_coefficient": 0.35
        + 0.6 * np.tanh(parameters["rolling_friction"])
        + 0.05 * np.tanh(parameters["friction"]),
    }


def test_secant_refinement_meets_the_target_where_the_model_is_wrong() -> None:
    """The secant asks the model once: from a prediction made for another simulator (worst
    error near 100 %), on a nonlinear, coupled one, every property comes within 1 % (the
    acceptance asks 5 %) in six triaxial points."""
    samples = [(p, _curved_simulator(p)) for p, _ in _dataset_samples()]
    steps = roundtrip.round_trip(
        RANGAL, _biased_model, _curved_simulator, refinements=6, samples=samples
    )
    assert steps[0].worst_error_pct > 20.0
    assert roundtrip.best_step(steps).worst_error_pct < 1.0
    assert all(s.query == steps[0].query for s in steps)  # the model is asked once


def test_secant_refinement_needs_dataset_points() -> None:
    with pytest.raises(CalibrationDataError, match="at least 5"):
        roundtrip.round_trip(RANGAL, _biased_model, _simulator, refinements=2, samples=[])
    steps = roundtrip.round_trip(RANGAL, _biased_model, _simulator, refinements=0)
    assert len(steps) == 1  # the ML prediction alone needs none
    with pytest.raises(CalibrationDataError, match="method"):
        roundtrip.round_trip(RANGAL, _biased_model, _simulator, method="newton")


def test_bad_targets_are_refused() -> None:
    with pytest.raises(CalibrationDataError, match="lack"):
        roundtrip.round_trip({"youngs_modulus": 1e8}, _biased_model, _simulator)
    with pytest.raises(CalibrationDataError, match="refinements"):
        roundtrip.round_trip(RANGAL, _biased_model, _simulator, refinements=-1)


def test_cli_round_trip_runs_the_real_triaxial_lab(small_training, tmp_path, capsys) -> None:
    """`dragline calibrate formation`: a saved model, one real (CI-sized) triaxial point, the
    report beside Table 3.4."""
    from dragline_sim.calibration import save_calibration_model
    from dragline_sim.calibration.cli import main

    save_calibration_model(small_training.model, tmp_path / "model")
    out = tmp_path / "trip"
    figures = tmp_path / "report" / "figures.json"
    argv = ["formation", str(tmp_path / "model"), "--refinements", "0", "--particles", "300",
            "--setting", "inertial_number=5e-4", "--setting", "max_axial_strain=0.05",
            "--out", str(out), "--figures", str(figures)]  # fmt: skip
    assert main(argv) == 0
    written = json.loads(figures.read_text())
    assert set(written["rangal_error_pct_before"]) == set(roundtrip.TABLE_3_4)
    assert written["rangal_error_pct_after"] == written["rangal_error_pct_before"]  # one step
    assert main(["formation", str(tmp_path / "model"), "--setting", "oops"]) == 2
    record = json.loads((out / "round_trip.json").read_text())
    (step,) = record["steps"]
    assert set(step["errors_pct"]) == set(roundtrip.TABLE_3_4)
    assert all(np.isfinite(v) for v in step["errors_pct"].values())
    assert 0.0 < step["simulated"]["poisson_ratio"] < 0.5
    markdown = (out / "round_trip.md").read_text()
    assert "| E_ym (GPa) | 0.28 | 0.257 | +8.21 |" in markdown
    captured = capsys.readouterr()
    assert "step 0" in captured.out
    # the synthetic rows' mu_f spans 0.25-0.50 (conftest): Rangal's 0.87 is beyond it
    (reason,) = record["outside_training"]
    assert reason.startswith("friction_coefficient = 0.87 is outside the training data's 0.25")
    assert f"warning: {reason}" in captured.err
    assert "outside the model's training data" in markdown
    # the point was checkpointed: a rerun reads it back instead of running it again
    checkpoint = out / "triaxial_points.jsonl"
    (stored,) = checkpoint.read_text().splitlines()
    assert main(argv) == 0
    assert "1 finished triaxial points" in capsys.readouterr().out
    assert checkpoint.read_text().splitlines() == [stored]
    assert json.loads((out / "round_trip.json").read_text())["steps"] == record["steps"]
