"""Outputs stay where they are asked to go (issue 23): a run, bucket-run or dataset name that is
not one safe path component is refused at parse time, with one line naming the field, a
non-zero exit and nothing written anywhere.

Each case runs the real CLI entry (``main(argv)``, one as a subprocess) on real files in a
temporary folder and compares the folder tree (and its parent) before and after.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from dragline_sim.bucket.cli import main as bucket_cli
from dragline_sim.cli import main as sim_cli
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

[box]
lo_m = [0.0, 0.0, 0.0]
hi_m = [0.04, 0.04, 0.2]
"""

BUCKET_SCENARIO = '[run]\nname = "NAME"\n\n[formation]\nbulk_density_kg_per_m3 = 1900.0\n'

DATASET_TOML = """[dataset]
name = "NAME"
description = "five surveyed ranges"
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


def tree(root: Path) -> set[str]:
    """Every path under ``root`` (relative), folders included."""
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _toml_string(name: str) -> str:
    return name.replace("\\", "\\\\").replace('"', '\\"')


def bad_names(tmp_path: Path) -> list[str]:
    return ["../x", "../../x", "..", ".", "", str(tmp_path / "elsewhere"), "a/b", ".hidden"]


def _one_error_line(err: str, field: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and field in lines[0], lines[0]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("index", range(8))
def test_a_dem_run_name_outside_out_is_refused(tmp_path: Path, capsys, index: int) -> None:
    work = tmp_path / "work"
    work.mkdir()
    name = bad_names(work)[index]
    path = work / "s.toml"
    path.write_text(DEM_SCENARIO.replace('"tiny"', f'"{_toml_string(name)}"'))
    before, around = tree(work), tree(tmp_path)
    code = sim_cli(["run", str(path), "--out", str(work / "out"), "--no-progress"])
    assert code != 0
    _one_error_line(capsys.readouterr().err, "simulation.name")
    assert tree(work) == before and tree(tmp_path) == around  # not even --out was made
    assert sim_cli(["check", str(path)]) != 0  # `check` refuses it too
    _one_error_line(capsys.readouterr().err, "simulation.name")


def test_the_sim_cli_refuses_a_parent_name_as_a_process(tmp_path: Path) -> None:
    work = tmp_path / "work"
    work.mkdir()
    path = work / "s.toml"
    path.write_text(DEM_SCENARIO.replace('"tiny"', '"../escaped"'))
    before = tree(tmp_path)
    done = subprocess.run(
        [sys.executable, "-m", "dragline_sim.cli", "run", str(path), "--out", str(work / "out")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2
    line = _one_error_line(done.stderr, "simulation.name")
    assert "'../escaped'" in line and "path separator" in line
    assert done.stdout == ""
    assert tree(tmp_path) == before and not (tmp_path / "escaped").exists()


@pytest.mark.parametrize("index", range(8))
def test_a_bucket_run_name_outside_out_is_refused(tmp_path: Path, capsys, index: int) -> None:
    work = tmp_path / "work"
    work.mkdir()
    name = bad_names(work)[index]
    path = work / "b.toml"
    path.write_text(BUCKET_SCENARIO.replace("NAME", _toml_string(name)))
    before = tree(tmp_path)
    code = bucket_cli(["run", str(path), "--out", str(work / "out"), "--no-progress"])
    assert code != 0
    _one_error_line(capsys.readouterr().err, "[run] name")
    assert tree(tmp_path) == before
    assert bucket_cli(["check", str(path)]) != 0
    _one_error_line(capsys.readouterr().err, "[run] name")


def _dataset(folder: Path, name: str) -> Path:
    folder.mkdir(parents=True)
    (folder / "dataset.toml").write_text(DATASET_TOML.replace("NAME", _toml_string(name)))
    rows = ["left_u_px,right_u_px,left_tilt_rad,right_tilt_rad,range_m"]
    rows += [f"{400 + k},{300 - k},0.0,0.0,{100 + k}" for k in range(6)]
    (folder / "data.csv").write_text("\n".join(rows) + "\n")
    return folder


@pytest.mark.parametrize("name", ["../../x", "..", "", "/abs/x", "a b"])
def test_a_loop_dataset_name_outside_the_reports_is_refused(
    tmp_path: Path, capsys, monkeypatch, name: str
) -> None:
    """Without --out the report goes to docs/reports/loop/<name>: a name that climbs out of it
    is refused before the loop runs."""
    work = tmp_path / "a" / "b"
    folder = _dataset(work / "data", name)
    monkeypatch.chdir(work)
    before = tree(tmp_path)
    assert loop_cli(["run", str(folder)]) != 0
    line = _one_error_line(capsys.readouterr().err, "[dataset]")
    assert "name" in line
    assert tree(tmp_path) == before


def test_example_survey_refuses_a_folder_name_that_is_no_dataset_name(
    tmp_path: Path, capsys
) -> None:
    before = tree(tmp_path)
    assert loop_cli(["example-survey", str(tmp_path / "my survey")]) != 0
    _one_error_line(capsys.readouterr().err, "dataset folder's name")
    assert tree(tmp_path) == before


def test_example_survey_writes_a_dataset_that_loads(tmp_path: Path, capsys) -> None:
    from dragline_sim.loop.dataset import load_dataset

    assert loop_cli(["example-survey", str(tmp_path / "survey"), "--rows", "8"]) == 0
    assert tree(tmp_path) == {"survey", "survey/data.csv", "survey/dataset.toml"}  # no .tmp
    dataset = load_dataset(tmp_path / "survey")
    assert dataset.name == "survey" and len(dataset) == 8
    assert b"\r" not in (tmp_path / "survey" / "data.csv").read_bytes()
