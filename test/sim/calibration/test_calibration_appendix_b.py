"""Appendix B: the shipped CSV against the thesis text, and Table 5.1 from its printed columns."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import SMALL_SEARCH

from dragline_sim.calibration import (
    APPENDIX_B_CSV,
    CalibrationDataError,
    appendix_b_features,
    evaluate_appendix_b,
    parse_appendix_b,
    read_appendix_b_csv,
    thesis_prediction_scores,
    write_appendix_b_csv,
)
from dragline_sim.calibration.appendix_b import APPENDIX_B_COLUMNS
from dragline_sim.calibration.reference import TABLE_5_1

THESIS_TEXT = Path("/work/shared/seed/dragline-thesis.txt")
needs_thesis = pytest.mark.skipif(not THESIS_TEXT.is_file(), reason="thesis text not present")

# Rows copied by hand from the thesis text (Appendix B): first, 15th and last.
FIRST = (0.261, -0.58, 0.312, 0.419, 1.0, 1.73, 3.773, 8.088, 3.773, 1.352)
FIFTEENTH = (0.251, -0.69, 0.411, 0.382, 1.75, 2.15, 3.459, 1.741, 3.459, 2.009)
LAST = (0.274, -0.71, 0.473, 0.364, 4.35, 1.06, 2.520, 4.342, 2.520, 1.124)


def _row(table, i):
    return tuple(float(table.column(c)[i]) for c in APPENDIX_B_COLUMNS)


def test_shipped_table_has_163_rows_with_the_printed_values():
    table = read_appendix_b_csv()
    assert table.rows == 163  # the text holds 163 rows, not 100
    assert _row(table, 0) == FIRST
    assert _row(table, 14) == FIFTEENTH
    assert _row(table, 162) == LAST
    # 15 rows repeat an earlier row exactly: 148 distinct formations
    assert len({_row(table, i) for i in range(table.rows)}) == 148


def test_thesis_fric_polyreg_column_repeats_emod_polyreg():
    table = read_appendix_b_csv()
    np.testing.assert_array_equal(table.column("fric_polyreg"), table.column("emod_polyreg_gpa"))


@needs_thesis
def test_shipped_csv_is_the_parse_of_the_thesis_text(tmp_path):
    parsed = parse_appendix_b(THESIS_TEXT.read_text())
    shipped = read_appendix_b_csv()
    assert parsed.rows == shipped.rows == 163
    for name in APPENDIX_B_COLUMNS:
        np.testing.assert_array_equal(parsed.column(name), shipped.column(name))
    np.testing.assert_array_equal(parsed.thesis_lines, shipped.thesis_lines)
    lines = THESIS_TEXT.read_text().splitlines()
    assert lines[int(parsed.thesis_lines[0]) - 1].split() == [
        "0.261",
        "-0.58",
        "0.312",
        "0.419",
        "1",
        "1.73",
        "3.773",
        "8.088",
        "3.773",
        "1.352",
    ]
    rewritten = write_appendix_b_csv(parsed, tmp_path / "b.csv")
    assert rewritten.read_text() == APPENDIX_B_CSV.read_text()


def test_parser_skips_headings_and_refuses_short_rows():
    text = "x\nAPPENDIX B\nheading\n\n" + "\t".join(["1"] * 10) + "\nAPPENDIX C\n1\t2\n"
    assert parse_appendix_b(text).rows == 1
    with pytest.raises(CalibrationDataError, match="9 numbers"):
        parse_appendix_b("APPENDIX B\n" + " ".join(["1"] * 9) + "\nAPPENDIX C\n")
    with pytest.raises(CalibrationDataError, match="headings"):
        parse_appendix_b("no appendix here")


def test_printed_predictions_reproduce_table_5_1():
    # An independent check: the thesis's own prediction columns give its Table 5.1, to within
    # one unit of its fourth decimal or 2e-5 relative: the columns are printed rounded to three
    # decimals (fric PolyReg gives RMSE 4.00009 and R^2 -43.4598; printed 4.0000, -43.4603).
    scores = thesis_prediction_scores(read_appendix_b_csv())
    for model in ("xgboost", "polynomial"):
        for target in ("effective_modulus", "friction"):
            printed = TABLE_5_1[model][target]
            assert scores[model][target].rmse == pytest.approx(printed["rmse"], rel=2e-5, abs=1e-4)
            assert scores[model][target].r2 == pytest.approx(printed["r2"], rel=2e-5, abs=1e-4)


def test_appendix_b_features_have_no_resilient_modulus():
    features = appendix_b_features(read_appendix_b_csv())
    assert features.values.shape == (163, 7)
    assert "res_modulus_gpa" not in features.names


@pytest.mark.parametrize("outer_folds", [None, 3])
def test_refit_runs_end_to_end(outer_folds):
    table = read_appendix_b_csv()
    result = evaluate_appendix_b(table, SMALL_SEARCH, outer_folds=outer_folds)
    for target in ("effective_modulus", "friction"):
        scored = result.actual[target].size
        assert scored == (163 if outer_folds else pytest.approx(0.2 * 163, abs=6))
        assert np.isfinite(result.xgboost[target].rmse) and np.isfinite(
            result.polynomial[target].rmse
        )
        assert len(result.hyper_parameters[target]) == (outer_folds or 1)
    assert result.scheme == ("3-fold cross-validation" if outer_folds else "80%/20% split")
