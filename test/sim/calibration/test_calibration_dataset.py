"""The triaxial dataset table: checks at the boundary and a CSV round trip."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import synthetic_columns

from dragline_sim.calibration import (
    CalibrationDataError,
    dataset_from_columns,
    read_dataset_csv,
    write_dataset_csv,
)
from dragline_sim.calibration.dataset import COLUMN_UNITS, dataset_digest


def test_csv_round_trip_keeps_every_value_and_the_digest(tmp_path):
    dataset = dataset_from_columns(synthetic_columns(20, seed=3))
    path = write_dataset_csv(dataset, tmp_path / "triaxial.csv")
    back = read_dataset_csv(path)
    for name in COLUMN_UNITS:
        np.testing.assert_array_equal(back.column(name), dataset.column(name))
    assert dataset_digest(back) == dataset_digest(dataset)
    assert back.source == str(path) and back.rows == 20


def test_digest_changes_with_any_value():
    columns = synthetic_columns(10)
    a = dataset_digest(dataset_from_columns(columns))
    columns["friction"] = columns["friction"].copy()
    columns["friction"][3] += 1e-9
    assert dataset_digest(dataset_from_columns(columns)) != a


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda c: c.pop("stiffness_ratio"), "lacks columns"),
        (lambda c: c.__setitem__("poisson_ratio", np.full(10, 1.0)), "below 1"),
        (lambda c: c.__setitem__("youngs_modulus", -c["youngs_modulus"]), "positive"),
        (lambda c: c["friction"].__setitem__(2, np.inf), "non-finite"),
        (lambda c: c.__setitem__("friction", c["friction"][:5]), "one length"),
    ],
)
def test_bad_columns_are_refused_with_the_reason(change, match):
    columns = {k: v.copy() for k, v in synthetic_columns(10).items()}
    change(columns)
    with pytest.raises(CalibrationDataError, match=match):
        dataset_from_columns(columns)


def test_unreadable_or_non_numeric_csv(tmp_path):
    with pytest.raises(CalibrationDataError, match="cannot read"):
        read_dataset_csv(tmp_path / "missing.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text(",".join(COLUMN_UNITS) + "\n" + ",".join(["x"] * len(COLUMN_UNITS)) + "\n")
    with pytest.raises(CalibrationDataError, match="non-numeric"):
        read_dataset_csv(bad)
