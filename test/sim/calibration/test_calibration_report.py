"""The report: figures.json layout, the Markdown beside Table 5.1, the PNG plots."""

from __future__ import annotations

import json

import pytest
from conftest import SMALL_SEARCH

from dragline_sim.calibration import (
    calibration_figures,
    calibration_markdown,
    evaluate_appendix_b,
    read_appendix_b_csv,
    write_calibration_report,
)

TARGETS = {"effective_modulus", "friction", "stiffness_ratio"}


@pytest.fixture(scope="module")
def appendix():
    table = read_appendix_b_csv()
    return table, evaluate_appendix_b(table, SMALL_SEARCH)


def test_figures_hold_held_out_and_appendix_scores(small_training, appendix):
    table, evaluation = appendix
    figures = calibration_figures(small_training, evaluation, table)
    assert figures["dataset_rows"] == 300 and figures["test_rows"] == 60
    for model in ("xgboost", "polynomial"):
        assert set(figures[model]) == TARGETS
        assert set(figures[model]["friction"]) == {"rmse", "r2"}
        assert set(figures["appendix_b"][model]) == {"effective_modulus", "friction"}
    fit = small_training.fits["effective_modulus"]
    assert figures["xgboost"]["effective_modulus"]["rmse"] == pytest.approx(
        fit.xgboost_metrics.rmse * 1e9
    )
    assert figures["units"]["effective_modulus"] == "Pa"
    assert figures["xgboost_learns"] == {
        t: "ln" if f.xgboost.log_target else "value" for t, f in small_training.fits.items()
    }
    assert figures["xgboost_learns"]["stiffness_ratio"] == "value"  # not a candidate for ln
    assert set(figures["xgboost_cv_rmse_by_scale"]) == {"friction"}
    assert figures["xgboost_scored_on_ln"] == ["effective_modulus"]  # a relative error
    assert figures["xgboost_learns"]["effective_modulus"] == "ln"
    assert set(figures["appendix_b"]["xgboost_learns"]) == {"effective_modulus", "friction"}
    b = figures["appendix_b"]
    assert (b["rows"], b["unique_rows"]) == (163, 148)
    printed = b["thesis_printed_predictions"]["xgboost"]["effective_modulus"]["rmse"]
    assert printed == pytest.approx(1.6072e9, rel=1e-4)
    assert figures["thesis_table_5_1"]["polynomial"]["friction"]["r2"] == -43.4603


def test_report_folder(small_training, appendix, tmp_path):
    table, evaluation = appendix
    paths = write_calibration_report(tmp_path / "report", small_training, evaluation, table)
    figures = json.loads(paths["figures"].read_text())
    assert figures == json.loads(json.dumps(calibration_figures(small_training, evaluation, table)))
    markdown = paths["markdown"].read_text()
    assert "1.6072 | 0.5413" in markdown  # Table 5.1's XGBoost emod, beside ours
    assert "4.0000 | -43.4603" in markdown
    assert "held out by triaxial point" in markdown
    assert "scale was chosen by the mean cross-validated RMSE" in markdown
    mu = figures["xgboost_cv_rmse_by_scale"]["friction"]
    assert f"value {mu['value']:.4g}, ln {mu['ln']:.4g}" in markdown
    assert "logarithm of E* and its search is scored by the RMSE of the logarithm" in markdown
    pngs = {name for name in paths if name not in ("figures", "markdown")}
    assert {"pred_friction", "gains_effective_modulus", "learning_stiffness_ratio"} <= pngs
    assert {
        "pdp_fric_coeff",
        "pdp_psn_ratio",
        "pdp_yng_modulus_gpa",
        "pdp_shear_modulus_gpa",
    } <= pngs
    assert {"appendix_b_pred_friction", "appendix_b_gains_effective_modulus"} <= pngs
    for name in pngs:
        assert paths[name].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({paths[name].name})" in markdown


def test_figures_without_results_hold_only_the_thesis_table():
    figures = calibration_figures()
    text = calibration_markdown(figures)
    assert text.startswith("# Calibration model")
    assert "dataset_rows" not in figures and "appendix_b" not in figures


def test_cli_train_writes_one_report_with_the_appendix_b_refit(synthetic_dataset, tmp_path):
    """`dragline calibrate train CSV --appendix-b`: the model is saved and loadable, and one
    figures.json holds both the held-out scores and the Appendix B section the issue asks."""
    from dragline_sim.calibration import load_calibration_model, write_dataset_csv
    from dragline_sim.calibration.cli import main

    csv = write_dataset_csv(synthetic_dataset, tmp_path / "dataset.csv")
    provenance = {"results": "r.jsonl", "points": 100, "tests": 300, "tests_outside_selection": 12,
                  "selection": {"earth_materials": {"poisson_ratio": [0.1, 0.5]}}}  # fmt: skip
    (tmp_path / "dataset.json").write_text(json.dumps(provenance))  # as `dataset` writes it
    code = main(
        ["train", str(csv), "--model", str(tmp_path / "model"), "--report",
         str(tmp_path / "report"), "--appendix-b", "--combinations", "2", "--cv-folds", "2",
         "--jobs", "2", "--no-progress"]
    )  # fmt: skip
    assert code == 0
    # the resumable search records, one per learnt target and scale, a header and two draws
    records = sorted((tmp_path / "model" / "search").glob("search-*.jsonl"))
    assert [r.name.split("-")[1] for r in records] == [
        "effective_modulus.ln_scored",
        "friction",
        "friction.ln",
        "stiffness_ratio",
    ]
    assert all(len(r.read_text().splitlines()) == 3 for r in records)
    figures = json.loads((tmp_path / "report" / "figures.json").read_text())
    assert figures["dataset_rows"] == 300
    assert figures["dataset_provenance"] == provenance
    markdown = (tmp_path / "report" / "calibration.md").read_text()
    assert "100 triaxial points, 312 usable tests, of which the 300 with earth-material" in markdown
    for section in (figures, figures["appendix_b"]):
        for model in ("xgboost", "polynomial"):
            assert {"effective_modulus", "friction"} <= set(section[model])
    model = load_calibration_model(tmp_path / "model")
    properties = {
        name: float(synthetic_dataset.column(name)[0])
        for name in ("youngs_modulus", "resilient_modulus", "poisson_ratio", "friction_coefficient")
    }
    assert {"effective_modulus", "friction"} <= set(model.predict(properties))


def test_a_provenance_that_does_not_describe_the_csv_is_not_recorded(tmp_path, capsys):
    from dragline_sim.calibration.cli import _provenance_beside

    csv = tmp_path / "d.csv"
    assert _provenance_beside(csv, 10) is None  # none beside it
    (tmp_path / "d.json").write_text('{"tests": 9}')
    assert _provenance_beside(csv, 10) is None
    assert "does not describe" in capsys.readouterr().err
    (tmp_path / "d.json").write_text('{"tests": 10')
    assert _provenance_beside(csv, 10) is None
    assert "not readable JSON" in capsys.readouterr().err
    (tmp_path / "d.json").write_text('{"tests": 10}')
    assert _provenance_beside(csv, 10) == {"tests": 10}
