"""Run a scenario into a run folder, with CSV time series, VTK frames and resumable checkpoints.

Run folder layout::

    <out>/<name>/scenario.toml     the scenario as run
                 timeseries.csv    step, time, energies, force on every boundary (N)
                 particles.pvd     ParaView collection of particles_<step>.vtp frames
                 meshes.pvd        ... of the meshes, if any
                 checkpoint.npz    latest state; a rerun resumes from it
                 summary.json      figures of the finished run
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.output import TimeSeriesCsv, write_mesh_vtk, write_particles_vtk, write_pvd
from dragline_sim.dem.scenario import Scenario, build_simulation, parse_scenario
from dragline_sim.errors import ConfigError
from dragline_sim.files import write_bytes, write_json, write_text


def _columns(sim: Simulation) -> list[str]:
    cols = [
        "step",
        "time_s",
        "kinetic_J",
        "rotational_J",
        "potential_J",
        "strain_J",
        "slip_work_J",
        "dashpot_work_J",
        "boundary_work_J",
        "balance_J",
        "max_speed_m_per_s",
        "contacts",
    ]
    for name in sim.boundary_forces():
        cols += [f"{name}_fx_N", f"{name}_fy_N", f"{name}_fz_N"]
    return cols


def _row(sim: Simulation) -> dict[str, float]:
    e = sim.energies()
    row = {
        "step": sim.step_count,
        "time_s": sim.time,
        "kinetic_J": e["kinetic"],
        "rotational_J": e["rotational"],
        "potential_J": e["potential"],
        "strain_J": e["strain"],
        "slip_work_J": e["slip_work"],
        "dashpot_work_J": e["dashpot_work"],
        "boundary_work_J": e["boundary_work"],
        "balance_J": e["balance"],
        "max_speed_m_per_s": sim.max_speed(),
        "contacts": sim.contact_count(),
    }
    for name, (force, _moment) in sim.boundary_forces().items():
        row[f"{name}_fx_N"], row[f"{name}_fy_N"], row[f"{name}_fz_N"] = force
    return row


def _same_run(saved_text: str, scenario: Scenario) -> bool:
    """Whether a saved scenario describes the same run, up to its number of steps and outputs
    (so a finished run can be extended by asking for more steps)."""
    saved = parse_scenario(saved_text, scenario.source_dir)
    free = {
        "steps": 0,
        "output_every": 0,
        "snapshot_every": 0,
        "checkpoint_every": 0,
        "threads": None,
    }
    return replace(saved.settings, **free) == replace(scenario.settings, **free) and replace(
        saved, settings=scenario.settings, text=""
    ) == replace(scenario, text="")


def truncate_csv_after_step(path: Path, last_step: int) -> int | None:
    """Drop the rows written after the checkpoint we resume from (they will be recomputed).

    The kept rows are the header and the complete rows (ended by their newline) whose ``step``
    (first column) is at most ``last_step``, byte for byte as they were, so line endings are
    never changed. Nothing is rewritten in place: when rows are dropped, the kept prefix is
    written to a new file that replaces the old one atomically, so a kill at any instant leaves
    either the old series or the cut one. Returns the step of the last kept row (None if the
    file is missing or holds no rows).
    """
    if not path.exists():
        return None
    data = path.read_bytes()
    header_end = data.find(b"\n")
    if header_end < 0:
        return None
    kept_end = header_end + 1
    last_kept = None
    while kept_end < len(data):
        line_end = data.find(b"\n", kept_end)
        if line_end < 0:
            break  # a row cut short by a kill
        first = data[kept_end:line_end].split(b",", 1)[0].strip()
        if not first.isdigit() or int(first) > last_step:
            break
        last_kept = int(first)
        kept_end = line_end + 1
    if kept_end != len(data):
        write_bytes(path, data[:kept_end])
    return last_kept


def check_series_reaches(path: Path, last_kept: int | None, checkpoint_step: int,
                         output_every: int) -> None:  # fmt: skip
    """Refuse to resume when the time series lost rows the checkpoint already passed (a file
    deleted or emptied by hand, or by a tool outside this one): carrying on would leave a gap
    without a word."""
    if output_every <= 0:
        return
    expected = (checkpoint_step // output_every) * output_every
    if last_kept is None or last_kept < expected:
        have = "no rows" if last_kept is None else f"rows up to step {last_kept}"
        raise ConfigError(
            f"{path} holds {have}, but the checkpoint is at step {checkpoint_step} and rows "
            f"were written every {output_every} steps up to {expected}: rows are missing. "
            "Rerun with --fresh, or restore the file, rather than resume with a gap"
        )


class RunFolder:
    """Writes a run's outputs; the frame lists feed the ParaView .pvd collections."""

    def __init__(self, folder: Path, sim: Simulation):
        self.folder = folder
        self.particle_frames: list[tuple[float, str]] = []
        self.mesh_frames: list[tuple[float, str]] = []
        self.csv = TimeSeriesCsv(folder / "timeseries.csv", _columns(sim))
        # a resumed run keeps the frames written up to its checkpoint
        for frames, pattern in ((self.particle_frames, "particles_*.vtp"),
                                (self.mesh_frames, "meshes_*.vtp")):  # fmt: skip
            for existing in sorted(folder.glob(pattern)):
                step = int(existing.stem.split("_")[1])
                if step <= sim.step_count:
                    frames.append((step * sim.dt, existing.name))

    def record(self, sim: Simulation) -> None:
        self.csv.append(_row(sim))

    def snapshot(self, sim: Simulation) -> None:
        name = f"particles_{sim.step_count:09d}.vtp"
        write_particles_vtk(
            self.folder / name,
            sim.position,
            sim.radius,
            {"velocity": sim.velocity, "spin": sim.spin, "force": sim.force,
             "particle_id": sim.particle_id},  # rows move when the run sorts them
        )
        self.particle_frames.append((sim.time, name))
        write_pvd(self.folder / "particles.pvd", self.particle_frames)
        if sim.meshes:
            vertices, faces, mesh_index = sim.mesh_surface()
            mesh_name = f"meshes_{sim.step_count:09d}.vtp"
            write_mesh_vtk(self.folder / mesh_name, vertices, faces, {"mesh_id": mesh_index})
            self.mesh_frames.append((sim.time, mesh_name))
            write_pvd(self.folder / "meshes.pvd", self.mesh_frames)


def run_scenario(
    scenario: Scenario, out_dir: str | Path, progress: bool = True, fresh: bool = False
) -> dict:
    """Run (or resume) a scenario in ``out_dir/<name>``; returns the summary dict."""
    s = scenario.settings
    folder = Path(out_dir) / s.name
    folder.mkdir(parents=True, exist_ok=True)
    checkpoint = folder / "checkpoint.npz"
    saved_scenario = folder / "scenario.toml"
    started = time.perf_counter()
    resumed = False
    if checkpoint.exists() and not fresh:
        if saved_scenario.exists() and not _same_run(saved_scenario.read_text(), scenario):
            raise ConfigError(
                f"{folder} holds a run of a different scenario; use another --out or --fresh"
            )
        sim = Simulation.load_checkpoint(checkpoint, threads=s.threads)
        series = folder / "timeseries.csv"
        last_kept = truncate_csv_after_step(series, sim.step_count)
        check_series_reaches(series, last_kept, sim.step_count, s.output_every)
        write_text(saved_scenario, scenario.text)  # the scenario as now run (steps may grow)
        resumed = True
    else:
        for stale in ("timeseries.csv", "checkpoint.npz", "summary.json"):
            (folder / stale).unlink(missing_ok=True)
        for stale in [*folder.glob("particles_*.vtp"), *folder.glob("meshes_*.vtp")]:
            stale.unlink()
        sim = build_simulation(scenario, progress=progress)
        write_text(saved_scenario, scenario.text)
    outputs = RunFolder(folder, sim)
    if not resumed:
        outputs.record(sim)
        if s.snapshot_every:
            outputs.snapshot(sim)
    intervals = [k for k in (s.output_every, s.snapshot_every, s.checkpoint_every) if k > 0]
    chunk = math.gcd(*intervals) if intervals else max(1, s.steps)

    def on_boundary(sim: Simulation) -> None:
        step = sim.step_count
        if s.output_every and step % s.output_every == 0:
            outputs.record(sim)
        if s.snapshot_every and step % s.snapshot_every == 0:
            outputs.snapshot(sim)
        if s.checkpoint_every and step % s.checkpoint_every == 0:
            sim.save_checkpoint(checkpoint)

    from tqdm import tqdm

    bar = tqdm(total=s.steps, initial=sim.step_count, desc=s.name, unit="step",
               disable=not progress)  # fmt: skip
    try:
        with bar:
            while sim.step_count < s.steps:
                # advance to the next multiple of the output intervals (or the end)
                target = min(s.steps, (sim.step_count // chunk + 1) * chunk)
                k = target - sim.step_count
                sim.step(k)
                bar.update(k)
                on_boundary(sim)
    finally:
        # on a blow-up or Ctrl-C the state may be broken or mid-step: the last periodic
        # checkpoint stays as it is, and a rerun resumes from there
        outputs.csv.close()
    sim.save_checkpoint(checkpoint)
    energies = sim.energies()
    summary = {
        "name": s.name,
        "steps": sim.step_count,
        "time_s": sim.time,
        "dt_s": sim.dt,
        "particles": int(len(sim.radius)),
        "contacts": sim.contact_count(),
        "max_speed_m_per_s": sim.max_speed(),
        "energies_J": energies,
        "boundary_forces_N": {k: f.tolist() for k, (f, _m) in sim.boundary_forces().items()},
        "resumed": resumed,
        "wall_time_s": time.perf_counter() - started,
        "folder": str(folder),
    }
    write_json(folder / "summary.json", summary)
    return summary
