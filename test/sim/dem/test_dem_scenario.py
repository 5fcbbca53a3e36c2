"""TOML scenarios and run folders: run, resume, outputs a user opens, clear errors.

Independent checks: the CSV is read back with the csv module, the VTK frames with xml.etree, and
a resumed run is compared with an uninterrupted one (same final state).
"""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from dragline_sim.cli import main as sim_cli
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.run import run_scenario
from dragline_sim.dem.scenario import load_scenario, parse_scenario
from dragline_sim.errors import ConfigError

SCENARIO = """
[simulation]
name = "tiny"
steps = 600
output_every = 100
snapshot_every = 300
checkpoint_every = 300
threads = 1
seed = 2

[particles]
source = "random"
count = 60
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


def _final(folder: Path) -> Simulation:
    return Simulation.load_checkpoint(folder / "checkpoint.npz")


def test_run_writes_outputs_and_resumes_to_the_same_state(tmp_path: Path) -> None:
    scenario = parse_scenario(SCENARIO)
    summary = run_scenario(scenario, tmp_path / "a", progress=False)
    folder = Path(summary["folder"])
    assert summary["steps"] == 600 and not summary["resumed"]
    rows = list(csv.DictReader((folder / "timeseries.csv").open()))
    assert [int(r["step"]) for r in rows] == [0, 100, 200, 300, 400, 500, 600]
    assert float(rows[-1]["min_z_fz_N"]) < 0  # the bed presses on the floor
    frames = ET.parse(folder / "particles.pvd").getroot().findall(".//DataSet")
    assert [f.get("file") for f in frames][-1] == "particles_000000600.vtp"
    piece = ET.parse(folder / frames[-1].get("file")).getroot().find(".//Piece")
    assert piece.get("NumberOfPoints") == "60"

    # interrupted run: 300 steps, then the same scenario with 600 resumes from the checkpoint
    short = parse_scenario(SCENARIO.replace("steps = 600", "steps = 300"))
    run_scenario(short, tmp_path / "b", progress=False)
    resumed = run_scenario(scenario, tmp_path / "b", progress=False)
    assert resumed["resumed"] and resumed["steps"] == 600
    a, b = _final(folder), _final(tmp_path / "b" / "tiny")
    np.testing.assert_array_equal(a.position, b.position)
    steps = [int(r["step"]) for r in csv.DictReader((tmp_path / "b/tiny/timeseries.csv").open())]
    assert steps == [0, 100, 200, 300, 400, 500, 600]  # no row lost or repeated


def test_resuming_a_different_scenario_is_refused(tmp_path: Path) -> None:
    run_scenario(parse_scenario(SCENARIO.replace("steps = 600", "steps = 100")), tmp_path)
    other = parse_scenario(SCENARIO.replace("friction = 0.4", "friction = 0.5"))
    with pytest.raises(ConfigError, match="different scenario"):
        run_scenario(other, tmp_path)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (("steps = 600", "stepz = 600"), "unknown keys"),
        (("friction = 0.4", "friction = -1"), "friction"),
        (('source = "random"', 'source = "magic"'), "particles.source"),
        (("[contact.ball]", "[contact.other]"), r"\[contact.ball\]"),
        (("count = 60", "count = 60 60"), "not valid TOML"),
        (('kind = "uniform"', 'kind = "nonsense"'), "kind"),
        (("[box]", "[[planes]]\nnormal = [0, 0, 1]\n\n[box]"), r"missing \['point_m'\]"),
        (("[box]", "[contact.walls]\nfriction = 0.1\n\n[box]"), r"unknown \[contact"),
    ],
)
def test_invalid_scenarios_name_the_problem(edit: tuple[str, str], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_scenario(SCENARIO.replace(*edit))


def test_cli_runs_and_reports_errors(tmp_path: Path, capsys) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(SCENARIO.replace("steps = 600", "steps = 50"))
    assert sim_cli(["check", str(path)]) == 0
    assert "ok" in capsys.readouterr().out
    assert sim_cli(["run", str(path), "--out", str(tmp_path / "runs"), "--no-progress"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads((tmp_path / "runs/tiny/summary.json").read_text())
    assert printed["steps"] == 50
    assert sim_cli(["run", str(tmp_path / "missing.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_a_packing_file_starts_a_run(tmp_path: Path) -> None:
    """A bed made elsewhere (CSV) is what the run starts from."""
    from dragline_sim.dem.packing_io import Packing, write_csv

    position = np.array([[0.01, 0.01, 0.005], [0.03, 0.01, 0.005], [0.02, 0.03, 0.02]])
    write_csv(tmp_path / "bed.csv", Packing.from_arrays(position, np.full(3, 0.004)))
    text = SCENARIO.replace('source = "random"', 'source = "file"\nfile = "bed.csv"')
    (tmp_path / "s.toml").write_text(text)
    from dragline_sim.dem.scenario import build_simulation

    sim = build_simulation(load_scenario(tmp_path / "s.toml"))
    np.testing.assert_array_equal(sim.position, position)
    assert np.all(sim.radius == 0.004)


def test_a_blow_up_writes_no_broken_checkpoint(tmp_path: Path) -> None:
    """A run that blows up raises, and leaves no checkpoint of its broken state behind."""
    from dragline_sim.errors import SimulationBlowUpError

    bad = parse_scenario(SCENARIO.replace("[simulation]", "[simulation]\ndt_s = 0.01"))
    with pytest.raises(SimulationBlowUpError):
        run_scenario(bad, tmp_path, progress=False)
    assert not (tmp_path / "tiny" / "checkpoint.npz").exists()
    rows = list(csv.DictReader((tmp_path / "tiny" / "timeseries.csv").open()))
    assert [int(r["step"]) for r in rows] == [0]  # what was recorded before the failure


def test_bundled_scenarios_parse() -> None:
    for path in sorted(Path(__file__).parents[3].joinpath("scenarios").glob("*.toml")):
        assert load_scenario(path).settings.steps > 0


def test_a_scenario_sorts_and_its_frames_carry_the_ids(tmp_path: Path) -> None:
    """``spatial_sort_every`` reaches the Simulation, rows keep their ids through the run and
    the checkpoint, VTK frames carry them, and a bad value is refused by name."""
    text = SCENARIO.replace("seed = 2", "seed = 2\nspatial_sort_every = 1")
    summary = run_scenario(parse_scenario(text), tmp_path, progress=False)
    final = _final(tmp_path / "tiny")
    assert final.spatial_sort_every == 1
    assert sorted(final.particle_id) == list(range(60))
    frame = ET.parse(tmp_path / "tiny" / "particles_000000600.vtp").getroot()
    ids = frame.find(".//DataArray[@Name='particle_id']")
    assert ids is not None and ids.get("type") == "Int64" and summary["steps"] == 600
    with pytest.raises(ConfigError, match="spatial_sort_every"):
        parse_scenario(SCENARIO.replace("seed = 2", "seed = 2\nspatial_sort_every = -2"))
