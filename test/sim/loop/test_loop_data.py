"""Honest data for the loop: dataset.toml keys are checked, a dataset may have one row, and
a cached DEM result is reused only when made with the same settings and code version.

References: the keys each table documents (docs/loop.md), and the calls a stand-in grid point
counts (a stale record must cost a new run, a current one none).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dragline_sim import provenance
from dragline_sim.errors import ConfigError
from dragline_sim.loop import triaxial_model
from dragline_sim.loop.dataset import MIN_ROWS, MIN_ROWS_FOR_EFFECTS, load_dataset
from dragline_sim.loop.triaxial_model import TriaxialFrictionModel

STEREO_TOML = """[dataset]
name = "survey"
description = "surveyed ranges"
data = "data.csv"
metric = "rmse"

[outcome]
column = "range_m"
unit = "m"

[conditions]
left_u_px = { unit = "px", description = "box centre column, left image" }
right_u_px = { unit = "px" }
left_tilt_rad = { unit = "rad" }
right_tilt_rad = { unit = "rad" }

[model]
name = "stereo_ranging"
baseline_m = 30.0
fx_px = 1116.0
cx_px = 319.5
"""


def _stereo(tmp_path, toml: str = STEREO_TOML, rows: int = 6):
    folder = tmp_path / "survey"
    folder.mkdir(exist_ok=True)
    (folder / "dataset.toml").write_text(toml)
    lines = ["left_u_px,right_u_px,left_tilt_rad,right_tilt_rad,range_m"]
    lines += [f"{400 + k},{300 - k},0.0,0.0,{100 + k}" for k in range(rows)]
    (folder / "data.csv").write_text("\n".join(lines) + "\n")
    return folder


def test_the_stereo_dataset_loads(tmp_path) -> None:
    assert len(load_dataset(_stereo(tmp_path))) == 6


@pytest.mark.parametrize(
    ("edit", "named", "suggestion", "valid"),
    [
        (('metric = "rmse"', 'metrc = "rmse"'), "'metrc'", "'metric'", "'order'"),
        (("[model]", "[modle]"), "'modle'", "'model'", "'conditions'"),
        (('unit = "m"', 'unit = "m"\ncolum = "x"'), "'colum'", "'column'", "'description'"),
        (('{ unit = "px" }', '{ unit = "px", descripton = "x" }'), "'descripton'",
         "'description'", "'unit'"),
        (("fx_px = 1116.0", "fx_pix = 1116.0"), "'fx_pix'", "'fx_px'", "'baseline_m'"),
    ],
)  # fmt: skip
def test_an_unknown_key_or_table_names_it_the_file_and_the_valid_ones(
    tmp_path, edit, named, suggestion, valid
) -> None:
    folder = _stereo(tmp_path, STEREO_TOML.replace(*edit, 1))
    with pytest.raises(ConfigError) as caught:
        load_dataset(folder)
    message = str(caught.value)
    assert str(folder / "dataset.toml") in message
    assert "unknown" in message and named in message
    assert f"did you mean {suggestion}?" in message
    assert "valid:" in message and valid in message.split("valid:")[1]


def test_model_settings_are_checked_per_model(tmp_path) -> None:
    """A triaxial setting in a stereo model's table is unknown there."""
    folder = _stereo(tmp_path, STEREO_TOML + 'results = "grid.jsonl"\n')
    with pytest.raises(ConfigError, match=r"\[model\] for model 'stereo_ranging'.*'results'"):
        load_dataset(folder)


def test_a_one_row_dataset_loads_and_an_empty_one_is_refused(tmp_path) -> None:
    assert MIN_ROWS == 1 < MIN_ROWS_FOR_EFFECTS == 5
    assert len(load_dataset(_stereo(tmp_path, rows=1))) == 1
    with pytest.raises(ConfigError, match="no data rows"):
        load_dataset(_stereo(tmp_path, rows=0))


def test_the_committed_rangal_dataset_is_one_measured_value() -> None:
    from pathlib import Path

    folder = Path(__file__).resolve().parents[3] / "scenarios" / "measured" / "rangal_triaxial"
    data = load_dataset(folder)
    assert len(data) == 1 and data.observed.tolist() == [0.87]
    assert data.conditions == ()  # the sources give no confining pressure
    assert "ONE measured value" in data.description
    assert "cannot support any effect" in data.description


# --- provenance ----------------------------------------------------------------------------


def test_code_version_changes_with_any_source_file(tmp_path, monkeypatch) -> None:
    package = tmp_path / "fake_simulator"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "engine.py").write_text("STEP = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    first = provenance.code_version(["fake_simulator"])
    assert provenance.code_version(["fake_simulator"]) == first and len(first) == 16
    (package / "engine.py").write_text("STEP = 2\n")
    second = provenance.code_version(["fake_simulator"])
    (package / "contact.py").write_text("")
    assert len({first, second, provenance.code_version(["fake_simulator"])}) == 3
    with pytest.raises(ConfigError, match="not an importable package"):
        provenance.code_version(["no_such_package_here"])


def test_settings_key_depends_on_values_not_order() -> None:
    a = provenance.settings_key({"x": 1.0, "y": [1, 2], "z": {"p": None}})
    assert a == provenance.settings_key({"z": {"p": None}, "y": (1, 2), "x": 1.0})
    assert a != provenance.settings_key({"x": 1.0, "y": [1, 2], "z": {"p": 0}})
    with pytest.raises(ConfigError):
        provenance.settings_key({"x": math.nan})


# --- the triaxial model's DEM cache --------------------------------------------------------

PRESSURES = [1e6, 2e6, 3e6]
CONFIG = {
    "effective_modulus_pa": 2.8e10, "friction": 0.87, "pressures_pa": PRESSURES,
    "rolling_grid": [1.0], "friction_grid": [2.0], "particle_count": 60,
}  # fmt: skip


class StandIn:
    """A closed-form grid point that counts its calls: mu_f rises with mu_r and pressure."""

    def __init__(self) -> None:
        self.calls = []

    def __call__(self, effective_modulus_pa, friction, stiffness_ratio, rolling_friction,
                 pressures_pa, particle_count, seed=0, protocol=None, code_version=""):  # fmt: skip
        self.calls.append((friction, rolling_friction, code_version, protocol))
        mu_f = [0.45 + 0.3 * rolling_friction + 0.01 * p / 1e6 for p in pressures_pa]
        return {"pressures_pa": pressures_pa, "friction_coefficient": mu_f}


def _model(tmp_path, stand_in, **config) -> TriaxialFrictionModel:
    config = {**CONFIG, "results": str(tmp_path / "grid.jsonl"), **config}
    return TriaxialFrictionModel(config, tmp_path, progress=False, grid_point=stand_in)


def test_the_same_settings_reuse_the_cache_with_no_new_run(tmp_path) -> None:
    stand_in = StandIn()
    first = _model(tmp_path, stand_in)
    assert len(stand_in.calls) == 3  # mu_r 0 and 1 at mu 0.87, mu 2 at mu_r 0
    assert first.cache["records_computed"] == 3 and first.cache["stale_records_not_used"] == 0
    again = _model(tmp_path, stand_in)
    assert len(stand_in.calls) == 3
    assert again.cache["records_reused"] == 3 and again.cache["records_computed"] == 0
    # each record says how it was made: the whole protocol and the code version
    record = json.loads((tmp_path / "grid.jsonl").read_text().splitlines()[0])
    assert record["params"]["code_version"] == provenance.code_version()
    assert record["params"]["protocol"]["max_axial_strain"] == 0.15
    assert record["params"]["protocol"]["inertial_number"] == 5e-4
    assert record["params"]["seed"] == 0 and record["params"]["particle_count"] == 60
    assert record["key"].endswith(provenance.settings_key(record["params"]))


def test_a_record_of_another_code_version_is_recomputed_not_reused(tmp_path, monkeypatch) -> None:
    stand_in = StandIn()
    monkeypatch.setattr(triaxial_model, "code_version", lambda: "0123456789abcdef")
    _model(tmp_path, stand_in)
    monkeypatch.undo()
    model = _model(tmp_path, stand_in)
    assert len(stand_in.calls) == 6
    assert {c[2] for c in stand_in.calls[3:]} == {provenance.code_version()}
    assert model.cache["stale_records_not_used"] == 3 and model.cache["records_reused"] == 0


def test_a_record_of_another_protocol_is_recomputed_not_reused(tmp_path, monkeypatch) -> None:
    """The earlier protocol (a 5 % strain cap, I = 2.5e-4) must not answer for the current."""
    stand_in = StandIn()
    current = triaxial_model.point_protocol

    def earlier(rolling_friction):
        return {**current(rolling_friction), "max_axial_strain": 0.05, "inertial_number": 2.5e-4}

    monkeypatch.setattr(triaxial_model, "point_protocol", earlier)
    _model(tmp_path, stand_in)
    monkeypatch.undo()
    model = _model(tmp_path, stand_in)
    assert len(stand_in.calls) == 6
    assert stand_in.calls[-1][3]["max_axial_strain"] == 0.15
    assert model.cache["stale_records_not_used"] == 3


def test_an_old_record_without_provenance_is_not_reused(tmp_path) -> None:
    """A record in the format before provenance (key "mu=...,mu_r=...", no protocol)."""
    old = {
        "key": "mu=0.87,mu_r=0", "result": {"pressures_pa": PRESSURES,
        "friction_coefficient": [0.9, 0.9, 0.9]}, "error": None,
        "params": {"effective_modulus_pa": 2.8e10, "stiffness_ratio": 1.0,
                   "pressures_pa": PRESSURES, "particle_count": 60, "friction": 0.87,
                   "rolling_friction": 0.0},
    }  # fmt: skip
    (tmp_path / "grid.jsonl").write_text(json.dumps(old) + "\n")
    stand_in = StandIn()
    model = _model(tmp_path, stand_in)
    assert len(stand_in.calls) == 3 and model.cache["stale_records_not_used"] == 1
    baseline = model.predict({"confining_pressure_pa": np.array(PRESSURES)}, {}, ())
    np.testing.assert_allclose(baseline, [0.46, 0.47, 0.48])  # the new run, not the 0.9s
    assert model.extra_figures({}, {}, ())["dem_grid"]["stale_records_not_used"] == 1


def test_a_row_without_pressure_is_predicted_by_the_mean_over_the_pressures(tmp_path) -> None:
    model = _model(tmp_path, StandIn())
    assert model.predict({}, {}, ()).tolist() == pytest.approx([0.47])
    rolled = model.predict({}, {"rolling_friction": 0.5}, ("rolling_resistance",))
    assert rolled.tolist() == pytest.approx([0.47 + 0.15])
    by_pressure = model.predict({"confining_pressure_pa": np.array([1.5e6])}, {}, ())
    assert by_pressure.tolist() == pytest.approx([0.465])


def test_a_failed_grid_point_is_an_error_naming_it(tmp_path) -> None:
    def broken(**params):
        raise RuntimeError("the DEM diverged")

    with pytest.raises(ConfigError, match="DEM grid points failed.*mu=0.87,mu_r=0,settings="):
        _model(tmp_path, broken)
