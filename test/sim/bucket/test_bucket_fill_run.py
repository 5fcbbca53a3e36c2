"""The reduced bucket-fill scenario end to end (scenarios/bucket/reduced.toml, < 2 minutes).

References: mass conservation (the particle count and total mass of the bed), the measuring
region's own definition (payload = mass of the particles inside it), and an uninterrupted run of
the same scenario (a run stopped and resumed from its checkpoint must end identically).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from dragline_sim.bucket.run import read_timeseries, run_bucket_fill
from dragline_sim.bucket.scenario import load_scenario
from dragline_sim.dem.engine import Simulation

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "bucket" / "reduced.toml"


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[dict, dict, Path]:
    out = tmp_path_factory.mktemp("bucket")
    summary = run_bucket_fill(load_scenario(SCENARIO), out, progress=False, log=lambda m: None)
    folder = Path(summary["folder"])
    return summary, read_timeseries(folder / "timeseries.csv"), folder


def test_no_particle_lost_or_gained(finished) -> None:
    summary, series, folder = finished
    with np.load(folder / "bed.npz") as bed:
        n_bed = len(bed["radius"])
    assert np.all(series["particles"] == n_bed)
    assert np.all(series["escaped"] == 0)
    assert summary["particles"] == n_bed


def test_payload_rises_on_average(finished) -> None:
    _, series, _ = finished
    dragging = series["drag_distance_m"] > 0
    d, p = series["drag_distance_m"][dragging], series["payload_t"][dragging]
    thirds = np.array_split(p, 3)
    means = [t.mean() for t in thirds]
    assert means[0] < means[1] < means[2], means
    assert np.corrcoef(d, p)[0, 1] > 0.8
    assert p[-1] > 0.2 * p.max() and p.max() > 0


def test_contact_and_formula_drag_forces_are_reported(finished) -> None:
    summary, series, folder = finished
    dragging = series["drag_distance_m"] > 0
    for column in ("drag_force_contact_n", "drag_force_formula_n", "f4_cutting_n"):
        assert np.all(np.isfinite(series[column]))
    assert series["drag_force_contact_n"][dragging].mean() > 0  # the material resists the drag
    assert series["drag_force_formula_n"][dragging].mean() > 0
    assert summary["mean_drag_force_contact_n"] > 0 and summary["mean_drag_force_formula_n"] > 0
    assert summary["drag_energy_contact_j"] > 0
    for name in (
        "filling_curve.png",
        "forces.png",
        "zones.png",
        "particles.pvd",
        "bucket.pvd",
        "summary.md",
        "bucket.stl",
        "scenario.toml",
    ):
        assert (folder / name).exists(), name


def test_payload_is_the_mass_in_the_measuring_region(finished) -> None:
    from dragline_sim.bucket.drag import drag_path
    from dragline_sim.bucket.formation import Bed
    from dragline_sim.bucket.geometry import to_bucket_frame
    from dragline_sim.bucket.shapes import bucket_shape

    summary, series, folder = finished
    scenario = load_scenario(folder / "scenario.toml")
    shape = bucket_shape(scenario)
    bed = Bed.load(folder / "bed.npz")
    path = drag_path(
        scenario.drag,
        shape.length_m,
        bed.bin_lo,
        bed.bin_hi,
        bed.surface_z_m,
        shape.surface.vertices,
    )
    sim = Simulation.load_checkpoint(folder / "checkpoint.npz", threads=1)
    local = to_bucket_frame(sim.position, path.rotation, path.lip_position(sim.time))
    inside = shape.region.contains(local)
    assert series["payload_kg"][-1] == pytest.approx(sim.mass[inside].sum())


def test_stopped_run_resumes_to_the_same_end(finished, tmp_path, monkeypatch) -> None:
    summary, series, folder = finished
    scenario = load_scenario(SCENARIO)
    (tmp_path / "reduced").mkdir()
    for name in ("bed.npz", "bed.json"):  # the same bed (its making is tested above)
        shutil.copy(folder / name, tmp_path / "reduced" / name)
    original_step = Simulation.step

    def failing_step(self, steps=1):
        if self.meshes and self.time > 1.2:  # mid-drag, after the checkpoints at 0.5 and 1.0 s
            raise KeyboardInterrupt
        return original_step(self, steps)

    monkeypatch.setattr(Simulation, "step", failing_step)
    with pytest.raises(KeyboardInterrupt):
        run_bucket_fill(scenario, tmp_path, progress=False, log=lambda m: None)
    monkeypatch.setattr(Simulation, "step", original_step)
    assert not (tmp_path / "reduced" / "summary.json").exists()
    resumed = run_bucket_fill(scenario, tmp_path, progress=False, log=lambda m: None)
    assert resumed["resumed"]
    again = read_timeseries(tmp_path / "reduced" / "timeseries.csv")
    assert np.all(np.diff(again["step"]) > 0)  # no duplicated or missing order after the resume
    np.testing.assert_array_equal(again["step"], series["step"])
    assert resumed["payload_t"] == summary["payload_t"]
    # a finished run is returned as it is
    assert json.loads((tmp_path / "reduced" / "summary.json").read_text()) == resumed


def test_a_torn_summary_is_made_again_from_the_final_checkpoint(finished, tmp_path) -> None:
    """The reported fault: a torn summary.json gave a JSONDecodeError traceback. The run is
    finished (its checkpoint is at the end), so the summary is computed again, equal to the
    first one but for the wall time."""
    summary, _, folder = finished
    copy = tmp_path / "reduced"
    shutil.copytree(folder, copy)
    text = (copy / "summary.json").read_text()
    (copy / "summary.json").write_text(text[: len(text) // 2])  # torn by something outside
    messages: list[str] = []
    again = run_bucket_fill(load_scenario(SCENARIO), tmp_path, progress=False, log=messages.append)
    assert any("summary.json is damaged" in m for m in messages), messages
    volatile = {"wall_time_s", "resumed", "folder"}
    assert {k: v for k, v in again.items() if k not in volatile} == {
        k: v for k, v in summary.items() if k not in volatile
    }
    assert json.loads((copy / "summary.json").read_text()) == again
