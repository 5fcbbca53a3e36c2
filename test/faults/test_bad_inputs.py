"""Physically impossible inputs are refused at every entry point (issue 23): a negative or zero
modulus or stiffness, Poisson's ratio outside (-1, 0.5), negative friction, no particles. Each
gives one line naming the field and a non-zero exit, and writes nothing.

The CLIs are called as ``main(argv)`` (the calibration one also as a process) on real files in
a temporary folder whose tree is compared before and after.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dragline_sim.bucket.cli import main as bucket_cli
from dragline_sim.calibration.cli import main as calibrate_cli
from dragline_sim.cli import main as sim_cli
from dragline_sim.errors import ConfigError
from dragline_sim.loop.cli import main as loop_cli

DEM_SCENARIO = """
[simulation]
name = "tiny"
steps = 20
output_every = 10
threads = 1

[particles]
source = "random"
count = 20
density_kg_per_m3 = 2500.0
size = { kind = "uniform", r_min_m = 0.003, r_max_m = 0.004 }
region_lo_m = [0.0, 0.0, 0.0]
region_hi_m = [0.04, 0.04, 0.06]

[contact.ball]
normal_stiffness = 1.0e4
friction = 0.4
normal_damping_ratio = 0.3

[box]
lo_m = [0.0, 0.0, 0.0]
hi_m = [0.04, 0.04, 0.2]
"""

BUCKET_SCENARIO = '[run]\nname = "b"\n\n[formation]\nbulk_density_kg_per_m3 = 1900.0\n'


def tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def one_error_line(err: str, *fields: str) -> str:
    """The single ``error: ...`` line of ``err``; it names every one of ``fields``."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), lines[0]
    assert "Traceback" not in err
    for field in fields:
        assert field in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("count = 20", "count = 0"), "particles.count"),
        (("count = 20", "count = -5"), "particles.count"),
        (("count = 20", "count = 2.5"), "particles.count"),
        (("density_kg_per_m3 = 2500.0", "density_kg_per_m3 = -2500.0"), "density_kg_per_m3"),
        (("density_kg_per_m3 = 2500.0", "density_kg_per_m3 = 0.0"), "density_kg_per_m3"),
        (("r_min_m = 0.003", "r_min_m = -0.003"), "r_min_m"),
        (("r_max_m = 0.004", "r_max_m = 0.0"), "r_max_m"),
        (("normal_stiffness = 1.0e4", "normal_stiffness = -1.0e4"), "normal_stiffness"),
        (("normal_stiffness = 1.0e4", "effective_modulus = -1.0e8"), "effective_modulus"),
        (("normal_stiffness = 1.0e4", "effective_modulus = 0.0"), "effective_modulus"),
        (("friction = 0.4", "friction = -1.0"), "friction"),
        (("friction = 0.4", 'friction = "high"'), "friction"),
        (("normal_damping_ratio = 0.3", "normal_damping_ratio = 1.5"), "normal_damping_ratio"),
        (("normal_damping_ratio = 0.3", "normal_damping_ratio = -0.1"), "normal_damping_ratio"),
        (("steps = 20", "steps = -1"), "simulation.steps"),
        (("steps = 20", "steps = 20\ndt_s = 0.0"), "simulation.dt_s"),
        (("steps = 20", "steps = 20\ndt_s = -1e-5"), "simulation.dt_s"),
        (("steps = 20", "steps = 20\ntime_step_safety = 0.0"), "time_step_safety"),
        (("steps = 20", "steps = 20\nlocal_damping = 1.0"), "local_damping"),
        (("threads = 1", "threads = 0"), "simulation.threads"),
        (("region_hi_m = [0.04, 0.04, 0.06]", "region_hi_m = [0.04, 0.0, 0.06]"), "region_hi_m"),
        (("region_hi_m = [0.04, 0.04, 0.06]", "region_hi_m = [0.04, 0.06]"), "region_hi_m"),
        (("hi_m = [0.04, 0.04, 0.2]", "hi_m = [0.04, 0.04, -0.2]"), "box.hi_m"),
    ],
)
def test_the_dem_scenario_refuses_impossible_values(
    tmp_path: Path, capsys, edit: tuple[str, str], field: str
) -> None:
    assert edit[0] in DEM_SCENARIO
    path = tmp_path / "s.toml"
    path.write_text(DEM_SCENARIO.replace(*edit))
    before = tree(tmp_path)
    assert sim_cli(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    line = one_error_line(capsys.readouterr().err, field, str(path))
    assert "time step must be positive and finite" not in line
    assert tree(tmp_path) == before
    assert sim_cli(["check", str(path)]) == 2
    one_error_line(capsys.readouterr().err, field)


def test_no_particles_is_named_not_an_infinite_time_step(tmp_path: Path, capsys) -> None:
    path = tmp_path / "s.toml"
    path.write_text(DEM_SCENARIO.replace("count = 20", "count = 0"))
    assert sim_cli(["check", str(path)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.endswith("particles.count (number of particles) must be an integer >= 1, got 0")


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ("effective_modulus_pa = -1.0e8", "effective_modulus_pa"),
        ("effective_modulus_pa = 0.0", "effective_modulus_pa"),
        ("friction = -0.5", "friction"),
        ("bucket_friction = -1.0", "bucket_friction"),
        ("stiffness_ratio = 0.0", "stiffness_ratio"),
        ("normal_damping_ratio = 1.0", "normal_damping_ratio"),
        ("porosity = 1.2", "porosity"),
        ("radius_scale = -1.0", "radius_scale"),
        ('friction = "x"', "friction"),
        ('size = { kind = "uniform", r_min_m = -0.1, r_max_m = 0.2 }', "r_min_m"),
    ],
)
def test_the_bucket_scenario_refuses_impossible_formations(
    tmp_path: Path, capsys, extra: str, field: str
) -> None:
    path = tmp_path / "b.toml"
    path.write_text(BUCKET_SCENARIO + extra + "\n")
    before = tree(tmp_path)
    assert bucket_cli(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    one_error_line(capsys.readouterr().err, field)
    assert tree(tmp_path) == before


@pytest.mark.parametrize(
    ("table", "field"),
    [
        ("[formation]\nbulk_density_kg_per_m3 = -1900.0\n", "bulk_density_kg_per_m3"),
        (
            '[formation]\nbulk_density_kg_per_m3 = 1900.0\n[bucket]\npreset = "esco_mark_iv"\n'
            "mass_kg = -1.0\n",
            "mass_kg",
        ),  # fmt: skip
        ("[run]\nseed = -1\n[formation]\nbulk_density_kg_per_m3 = 1900.0\n", "seed"),
        ("[run]\nthreads = 0\n[formation]\nbulk_density_kg_per_m3 = 1900.0\n", "threads"),
    ],
)
def test_the_bucket_scenario_refuses_other_impossible_values(
    tmp_path: Path, capsys, table: str, field: str
) -> None:
    path = tmp_path / "b.toml"
    path.write_text(table)
    assert bucket_cli(["check", str(path)]) == 2
    one_error_line(capsys.readouterr().err, field)


PREDICT = ["--youngs-modulus", "2.8e8", "--resilient-modulus", "2.35e8",
           "--poisson-ratio", "0.36", "--friction-coefficient", "0.87"]  # fmt: skip


def _with(argv: list[str], flag: str, value: str) -> list[str]:
    """``argv`` as ``--flag=value`` items (a negative value then reads as a value), ``flag``
    set to ``value``."""
    pairs = dict(zip(argv[::2], argv[1::2], strict=True)) | {flag: value}
    return [f"{k}={v}" for k, v in pairs.items()]


BAD_PROPERTIES = [
    ("--youngs-modulus", "-2.8e8"),
    ("--youngs-modulus", "0"),
    ("--resilient-modulus", "-1"),
    ("--poisson-ratio", "0.7"),
    ("--poisson-ratio", "0.5"),
    ("--poisson-ratio", "-1.0"),
    ("--friction-coefficient", "-1"),
    ("--youngs-modulus", "nan"),
    ("--friction-coefficient", "inf"),
]


@pytest.mark.parametrize(("flag", "value"), BAD_PROPERTIES)
def test_calibrate_predict_refuses_impossible_properties(
    tmp_path: Path, capsys, flag: str, value: str
) -> None:
    """Refused before any model is read: no micro-parameters, no training-range warning."""
    assert calibrate_cli(["predict", str(tmp_path / "no_model"), *_with(PREDICT, flag, value)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    one_error_line(captured.err, flag)


def test_calibrate_predict_refuses_a_negative_modulus_as_a_process(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "dragline_sim.calibration.cli", "predict", str(tmp_path),
         "--youngs-modulus=-2.8e8", "--resilient-modulus=2.35e8", "--poisson-ratio=0.36",
         "--friction-coefficient=0.87"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 2 and done.stdout == ""
    line = one_error_line(done.stderr, "--youngs-modulus", "-2.8e+08")
    assert "warning" not in done.stderr and "positive" in line


@pytest.mark.parametrize(("flag", "value"), BAD_PROPERTIES[:7])
def test_calibrate_formation_refuses_impossible_targets(
    tmp_path: Path, capsys, flag: str, value: str
) -> None:
    out = tmp_path / "round_trip"
    before = tree(tmp_path)
    argv = ["formation", str(tmp_path / "no_model"), f"{flag}={value}", "--out", str(out)]
    assert calibrate_cli(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    one_error_line(captured.err, flag)
    assert tree(tmp_path) == before


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--particles", "10"], "particle_count"),
        (["--particles", "0"], "--particles"),
        (["--refinements", "-1"], "--refinements"),
        (["--setting", "packing_friction=-1"], "packing_friction"),
        (["--setting", "normal_damping_ratio=1.5"], "normal_damping_ratio"),
        (["--setting", "porosity=2"], "porosity"),
        (["--setting", "colour=2"], "colour"),
    ],
)
def test_calibrate_formation_refuses_impossible_settings(
    tmp_path: Path, capsys, args: list[str], field: str
) -> None:
    before = tree(tmp_path)
    argv = ["formation", str(tmp_path / "no_model"), *args, "--out", str(tmp_path / "o")]
    assert calibrate_cli(argv) == 2
    one_error_line(capsys.readouterr().err, field)
    assert tree(tmp_path) == before


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--points", "0"], "--points"),
        (["--particles", "0"], "particle_count"),
        (["--workers", "0"], "--workers"),
        (["--stage", "0"], "--stage"),
    ],
)
def test_calibrate_generate_refuses_impossible_counts(
    tmp_path: Path, capsys, args: list[str], field: str
) -> None:
    results = tmp_path / "results.jsonl"
    assert calibrate_cli(["generate", *args, "--results", str(results), "--no-progress"]) == 2
    one_error_line(capsys.readouterr().err, field)
    assert tree(tmp_path) == set()


@pytest.mark.parametrize(
    ("settings", "field"),
    [
        ({"particle_count": 0}, "particle_count"),
        ({"particle_density_kg_per_m3": -2650.0}, "particle_density_kg_per_m3"),
        ({"packing_friction": -0.1}, "packing_friction"),
        ({"wall_friction": -0.1}, "wall_friction"),
        ({"rolling_friction": math.inf}, "rolling_friction"),
        ({"normal_damping_ratio": 1.0}, "normal_damping_ratio"),
        ({"rolling_damping_ratio": -0.5}, "rolling_damping_ratio"),
        ({"porosity": "0.4"}, "porosity"),
    ],
)
def test_triaxial_settings_refuse_impossible_values(settings: dict, field: str) -> None:
    from dragline_sim.triaxial.settings import TriaxialSettings

    with pytest.raises(ConfigError, match=field):
        TriaxialSettings.from_mapping(settings)


def test_triaxial_properties_refuse_impossible_inputs() -> None:
    from dragline_sim.triaxial.properties import mohr_coulomb, triaxial_properties

    eps = np.linspace(0.0, 0.02, 50)
    sigma = 1e6 + 1e8 * eps
    with pytest.raises(ConfigError, match="pressure_pa"):
        triaxial_properties(eps, -0.3 * eps, sigma, 0.0)
    with pytest.raises(ConfigError, match="resilient_fraction"):
        triaxial_properties(eps, -0.3 * eps, sigma, 1e6, resilient_fraction=1.5)
    with pytest.raises(ConfigError, match="one length"):
        triaxial_properties(eps, -0.3 * eps[:-1], sigma, 1e6)
    with pytest.raises(ConfigError, match="confining pressures"):
        mohr_coulomb([-1e6, 2e6], [2e6, 3e6])


DATASET_TOML = """[dataset]
name = "survey"
description = "six surveyed ranges"
data = "data.csv"

[outcome]
column = "range_m"
unit = "m"

[conditions]
left_u_px = { unit = "px" }
right_u_px = { unit = "px" }
left_tilt_rad = { unit = "rad" }
right_tilt_rad = { unit = "rad" }

[model]
name = "stereo_ranging"
baseline_m = 30.0
fx_px = 1116.0
cx_px = 319.5
"""


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (("baseline_m = 30.0", "baseline_m = -30.0"), "baseline_m"),
        (("fx_px = 1116.0", "fx_px = 0.0"), "fx_px"),
        (("cx_px = 319.5", "cx_px = 319.5\nfriction = -1.0"), "friction"),
        (("cx_px = 319.5", "cx_px = 319.5\neffective_modulus_pa = -1e9"), "effective_modulus_pa"),
    ],
)
def test_a_loop_dataset_refuses_impossible_model_settings(
    tmp_path: Path, capsys, edit: tuple[str, str], field: str
) -> None:
    folder = tmp_path / "survey"
    folder.mkdir()
    (folder / "dataset.toml").write_text(DATASET_TOML.replace(*edit))
    rows = ["left_u_px,right_u_px,left_tilt_rad,right_tilt_rad,range_m"]
    rows += [f"{400 + k},{300 - k},0.0,0.0,{100 + k}" for k in range(6)]
    (folder / "data.csv").write_text("\n".join(rows) + "\n")
    before = tree(tmp_path)
    assert loop_cli(["run", str(folder), "--out", str(tmp_path / "report")]) == 2
    one_error_line(capsys.readouterr().err, f"[model] {field}")
    assert tree(tmp_path) == before


@pytest.mark.parametrize(("args", "field"), [(["--rows", "0"], "--rows")])
def test_example_survey_refuses_impossible_options(
    tmp_path: Path, capsys, args: list[str], field: str
) -> None:
    assert loop_cli(["example-survey", str(tmp_path / "s"), *args]) == 2
    one_error_line(capsys.readouterr().err, field)
    assert tree(tmp_path) == set()
