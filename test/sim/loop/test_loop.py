"""The measured-data loop on data with an effect nobody declared.

The "measured" stereo surveys are made by :func:`synthetic_survey` with a rig error switched
on (the truth); the loop is run from the declared model (the nominal rig) and must name that
effect, recover its size within 25 % and at least halve the held-out error. A control survey
with no hidden error must give "none supported". References: the errors put into the data.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dragline_perception.loop_models import StereoRangingModel
from dragline_perception.ranging.rig_errors import RigErrors, synthetic_survey
from dragline_sim.errors import ConfigError
from dragline_sim.loop.cli import main as loop_main
from dragline_sim.loop.dataset import Column, MeasuredDataset, load_dataset, write_dataset
from dragline_sim.loop.decide import NONE_SUPPORTED, run_loop

RIG = {"baseline_m": 30.0, "fx_px": 1116.0, "cx_px": 319.5}
CONDITIONS = tuple(
    Column(name, "px" if name.endswith("_px") else "rad")
    for name in ("left_u_px", "right_u_px", "left_tilt_rad", "right_tilt_rad")
)


def _survey(errors: RigErrors, seed: int = 0, rows: int = 40) -> MeasuredDataset:
    return MeasuredDataset(
        name="survey",
        description="synthetic stereo survey with a hidden rig error",
        model="stereo_ranging",
        model_config=RIG,
        conditions=CONDITIONS,
        outcome=Column("range_m", "m"),
        metric="rmse",
        table=synthetic_survey(rows, errors=errors, seed=seed, **RIG),
        order="time_s",
    )


@pytest.mark.parametrize("seed", [0, 1])
def test_hidden_tilt_bias_is_named_sized_and_removed(seed: int) -> None:
    truth = math.radians(0.5)
    data = _survey(RigErrors(left_tilt_bias_rad=truth, right_tilt_bias_rad=truth), seed)
    result = run_loop(StereoRangingModel(RIG), data)
    figures = result.figures()
    assert figures["chosen_effects"][0] == "tilt_bias"
    # ranges alone barely tell a tilt bias of both sensors from one camera's principal point
    # (both change the parallax); on 40 rows with +-14 degrees of bearing the verdict may say so
    assert figures["chosen_effect"] == "tilt_bias" or figures["chosen_effect"].startswith(
        "indistinguishable: tilt_bias, "
    )
    assert figures["effect_parameters"]["tilt_bias_rad"] == pytest.approx(truth, rel=0.25)
    assert figures["error_after"] <= 0.5 * figures["error_before"]
    # the baseline's residuals showed it: a trend against the model's own range
    assert (
        "trend" in figures["residual_structure_before"]["variables"]["predicted_range_m"]["flags"]
    )


def test_hidden_baseline_error_is_named_and_sized() -> None:
    data = _survey(RigErrors(baseline_error_m=0.6), seed=2)
    figures = run_loop(StereoRangingModel(RIG), data).figures()
    assert figures["chosen_effect"] == "baseline_error"
    assert figures["effect_parameters"]["baseline_error_m"] == pytest.approx(0.6, rel=0.25)
    assert figures["error_after"] <= 0.5 * figures["error_before"]


@pytest.mark.parametrize("seed", [0, 3])
def test_control_without_hidden_effect_supports_none(seed: int) -> None:
    figures = run_loop(StereoRangingModel(RIG), _survey(RigErrors(), seed)).figures()
    assert figures["chosen_effect"] == NONE_SUPPORTED
    assert figures["error_after"] == figures["error_before"]
    assert all(not c["supported"] for c in figures["candidates"])


def test_cli_writes_the_report_and_figures(tmp_path) -> None:
    folder = tmp_path / "survey"
    assert loop_main(["example-survey", str(folder), "--tilt-bias-deg", "0.5"]) == 0
    out = tmp_path / "report"
    assert loop_main(["run", str(folder), "--out", str(out)]) == 0
    figures = json.loads((out / "figures.json").read_text())
    for key in ("chosen_effect", "effect_parameters", "error_before", "error_after", "candidates"):
        assert key in figures
    assert figures["chosen_effect"] == "tilt_bias"
    assert {"name", "held_out_error", "aicc"} <= set(figures["candidates"][0])
    assert (out / "residuals.png").stat().st_size > 0
    assert "Verdict: tilt_bias" in (out / "report.md").read_text()


def test_dataset_round_trip_and_clear_errors(tmp_path) -> None:
    data = _survey(RigErrors(), rows=12)
    path = write_dataset(tmp_path / "d", data)
    again = load_dataset(path.parent)
    for name, values in data.table.items():
        np.testing.assert_array_equal(again.table[name], values)
    assert again.model_config == RIG and again.order == "time_s"
    csv = (tmp_path / "d" / "data.csv").read_text().splitlines()
    csv[3] = csv[3].replace(csv[3].split(",")[1], "n/a", 1)
    (tmp_path / "d" / "data.csv").write_text("\n".join(csv) + "\n")
    with pytest.raises(ConfigError, match="left_u_px.*row 3"):
        load_dataset(tmp_path / "d")
    toml = (tmp_path / "d" / "dataset.toml").read_text()
    (tmp_path / "d" / "dataset.toml").write_text(toml.replace('column = "range_m"', 'column = "x"'))
    with pytest.raises(ConfigError, match="no column"):
        load_dataset(tmp_path / "d")
    with pytest.raises(ConfigError, match="cannot read"):
        load_dataset(tmp_path / "missing")


def _newlands(tmp_path, payload_t, simulated):
    """The Newlands dataset format with given payloads, against a report of simulated runs."""
    import shutil
    from pathlib import Path

    source = Path(__file__).resolve().parents[3] / "scenarios" / "measured" / "newlands_payloads"
    folder = tmp_path / "newlands"
    shutil.copytree(source, folder)
    report = tmp_path / "figures.json"
    report.write_text(
        json.dumps({"runs": [{"density_kg_per_m3": d, "payload_t": p} for d, p in simulated]})
    )
    toml = (folder / "dataset.toml").read_text()
    toml = "\n".join(
        f'simulation_report = "{report}"' if line.startswith("simulation_report") else line
        for line in toml.splitlines()
    )
    (folder / "dataset.toml").write_text(toml + "\n")
    if payload_t is not None:
        rows = (folder / "data.csv").read_text().splitlines()
        rows = [rows[0]] + [
            ",".join([*row.split(",")[:2], f"{p:.3f}"])
            for row, p in zip(rows[1:], payload_t, strict=True)
        ]
        (folder / "data.csv").write_text("\n".join(rows) + "\n")
    return folder


SIMULATED = [(1850, 66.0), (1900, 70.0), (1960, 74.5), (1960, 80.0), (1930, 72.0), (1900, 69.0)]


def test_newlands_hidden_capacity_gain_is_named_and_sized(tmp_path) -> None:
    """Ten payloads made from the simulated line times 1.3 with 2 % noise: the loop must name
    heaped_capacity with a gain of 0.3 (within 25 %) and at least halve the held-out error."""
    from dragline_sim.loop.models import model_for

    density = np.array([2020, 1910, 1780, 1860, 1830, 1770, 1990, 1880, 1830, 1870], float)
    line = np.polyfit(*np.array(SIMULATED).T, 1)
    noise = 1.0 + 0.02 * np.random.default_rng(0).standard_normal(10)
    folder = _newlands(tmp_path, 1.3 * np.polyval(line, density) * noise, SIMULATED)
    data = load_dataset(folder)
    figures = run_loop(model_for(data), data).figures()
    assert figures["chosen_effect"] == "heaped_capacity"
    assert figures["effect_parameters"]["capacity_gain"] == pytest.approx(0.3, rel=0.25)
    assert figures["error_after"] <= 0.5 * figures["error_before"]
    extra = figures["model_figures"]
    assert extra["thesis_weighted_error_pct_of_pfc"] == 16.55
    assert extra["simulated_runs"] == len(SIMULATED)


def test_newlands_field_data_run_from_one_command(tmp_path) -> None:
    """The committed Table 3.6 dataset runs end to end (against a stand-in report of runs)."""
    folder = _newlands(tmp_path, None, SIMULATED)
    out = tmp_path / "report"
    assert loop_main(["run", str(folder), "--out", str(out)]) == 0
    figures = json.loads((out / "figures.json").read_text())
    assert figures["rows"] == 10 and figures["metric"] == "mean_abs_pct"
    assert "thesis_weighted_error_pct_before" in figures["model_figures"]
    assert "What these data can support" in (out / "report.md").read_text()


def _stand_in_triaxial(effective_modulus_pa, friction, stiffness_ratio, rolling_friction,
                       pressures_pa, particle_count, seed=0, **provenance):  # fmt: skip
    """A closed-form stand-in for the DEM grid point (the real one takes minutes): mu_f rises
    with mu_r towards 0.9 and hardly with mu, as bench/triaxial_rolling.py measured."""
    base = 0.46 + 0.02 * math.log(friction / 0.87 + 1.0)
    value = base + (0.9 - base) * (1.0 - math.exp(-2.0 * rolling_friction))
    return {"pressures_pa": pressures_pa, "friction_coefficient": [value] * len(pressures_pa)}


def _triaxial_dataset(tmp_path, monkeypatch, observed):
    from dragline_sim.loop import models, triaxial_model

    monkeypatch.setattr(triaxial_model, "triaxial_grid_point", _stand_in_triaxial)
    pressures = [1e6, 1.5e6, 2e6, 2.5e6, 3e6, 3.5e6]
    config = {
        "effective_modulus_pa": 2.8e10, "friction": 0.87, "pressures_pa": pressures,
        "rolling_grid": [0.25, 0.5, 1.0, 2.0], "friction_grid": [2.0, 5.0],
        "results": str(tmp_path / "grid.jsonl"),
    }  # fmt: skip
    data = MeasuredDataset(
        "triaxial", "stand-in", "triaxial_friction", config,
        (Column("confining_pressure_pa", "Pa"),), Column("friction_coefficient", "-"),
        "mean_abs_pct",
        {"confining_pressure_pa": np.array(pressures), "friction_coefficient": observed},
    )  # fmt: skip
    return models.TriaxialFrictionModel(config, tmp_path, progress=False), data


def test_triaxial_hidden_rolling_resistance_is_named(tmp_path, monkeypatch) -> None:
    truth = 0.6
    noise = 1.0 + 0.005 * np.random.default_rng(0).standard_normal(6)
    observed = _stand_in_triaxial(0, 0.87, 1, truth, [0.0] * 6, 0)["friction_coefficient"]
    model, data = _triaxial_dataset(tmp_path, monkeypatch, np.array(observed) * noise)
    figures = run_loop(model, data).figures()
    assert figures["chosen_effect"] == "rolling_resistance"
    # the grid is linear between 0.5 and 1.0, the truth curved: within 25 % all the same
    assert figures["effect_parameters"]["rolling_friction"] == pytest.approx(truth, rel=0.25)
    assert figures["error_after"] <= 0.5 * figures["error_before"]
    assert (tmp_path / "grid.jsonl").exists()  # the grid is kept for the next call


def test_triaxial_control_supports_none(tmp_path, monkeypatch) -> None:
    noise = 1.0 + 0.005 * np.random.default_rng(1).standard_normal(6)
    observed = _stand_in_triaxial(0, 0.87, 1, 0.0, [0.0] * 6, 0)["friction_coefficient"]
    model, data = _triaxial_dataset(tmp_path, monkeypatch, np.array(observed) * noise)
    assert run_loop(model, data).figures()["chosen_effect"] == NONE_SUPPORTED


def test_the_report_says_when_too_few_rows_can_support_nothing(tmp_path) -> None:
    """With 5 rows the smallest one-sided Wilcoxon p is 2^-5 = 0.031, above 0.05 / 2: the
    rule cannot support any effect, and the report must say so rather than imply a search."""
    from dragline_sim.loop.report import write_report

    data = _survey(RigErrors(left_tilt_bias_rad=0.01, right_tilt_bias_rad=0.01), rows=5)
    result = run_loop(StereoRangingModel(RIG), data, effects=["tilt_bias", "baseline_error"])
    assert result.chosen_effect == NONE_SUPPORTED
    write_report(tmp_path, result)
    assert "cannot support any effect" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize(
    ("effect", "errors", "name", "truth"),
    [
        ("tilt_bias", {"left_tilt_bias_rad": 0.0087, "right_tilt_bias_rad": 0.0087},
         "tilt_bias_rad", 0.0087),
        ("tilt_scale", {"tilt_scale_error": 0.005}, "tilt_scale_error", 0.005),
        ("baseline_error", {"baseline_error_m": 0.6}, "baseline_error_m", 0.6),
        ("lens_distortion", {"radial_distortion_k1": 0.3}, "radial_distortion_k1", 0.3),
        ("mounting_offset", {"forward_offset_m": 3.0}, "forward_offset_m", 3.0),
    ],
)  # fmt: skip
def test_each_rig_error_is_estimable_from_known_ranges(effect, errors, name, truth) -> None:
    """A survey of 60 objects seen up to 14 degrees off each camera's axis (wide enough for
    the lens's distortion to show) with one rig error hidden: the loop names it and sizes it
    within 25 %. (A *difference* between the two tilt biases moves objects sideways, hardly
    in range: a survey of ranges alone cannot size it, and the loop says none.)"""
    table = synthetic_survey(
        60, errors=RigErrors(**errors), seed=0, aim_error_rad=math.radians(14.0), **RIG
    )
    data = MeasuredDataset(
        "survey", "wide survey", "stereo_ranging", RIG, CONDITIONS, Column("range_m", "m"),
        "rmse", table, order="time_s",
    )  # fmt: skip
    figures = run_loop(StereoRangingModel(RIG), data).figures()
    assert figures["chosen_effect"] == effect
    assert figures["effect_parameters"][name] == pytest.approx(truth, rel=0.25)
    assert figures["error_after"] <= 0.5 * figures["error_before"]
