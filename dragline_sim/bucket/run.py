"""One bucket-fill run into a run folder, resumable (thesis 3.3).

Run folder layout::

    <out>/<name>/scenario.toml      the scenario as run
                 bed.npz, bed.json  the calibrated formation bed and what it depends on
                 bucket.stl         the bucket as simulated (bucket frame)
                 timeseries.csv     one row per measurement (measure.COLUMNS)
                 particles.pvd      ParaView collections of the VTK frames
                 bucket.pvd
                 checkpoint.npz     latest state; a rerun resumes from it
                 filling_curve.png, forces.png, zones.png
                 summary.json, summary.md

A finished run (summary.json present, same scenario) is returned as it is; a different scenario
in the same folder is an error unless ``fresh``.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import time
from pathlib import Path

import numpy as np

from dragline_sim.bucket.drag import DragPath, drag_path
from dragline_sim.bucket.formation import Bed, Packing, build_bed, deposit
from dragline_sim.bucket.measure import COLUMNS, BucketState, measure
from dragline_sim.bucket.scenario import BucketScenario, parse_scenario
from dragline_sim.bucket.shapes import BucketShape, bucket_shape
from dragline_sim.dem.boundaries import TriangleMesh, box_walls
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.output import TimeSeriesCsv, write_mesh_vtk, write_particles_vtk, write_pvd
from dragline_sim.dem.run import check_series_reaches, truncate_csv_after_step
from dragline_sim.errors import ConfigError
from dragline_sim.files import write_json, write_text


def bin_box(scenario: BucketScenario, shape: BucketShape):
    """(lo, hi) of the bin's material, from the bucket's dimensions and the bin multiples."""
    return scenario.bin.box(shape.length_m, shape.width_m, shape.height_m)


def _logging_to(path: Path, log):
    """A log function that also appends time-stamped lines to ``path`` (the run's run.log, so
    that a run inside a quiet sweep can be followed)."""

    def both(message: str) -> None:
        with path.open("a") as f:
            f.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {message}\n")
        log(message)

    return both


def with_available_threads(scenario: BucketScenario, log=print) -> BucketScenario:
    """The scenario with run.threads capped at the Numba threads this process has (a machine,
    or NUMBA_NUM_THREADS, with fewer)."""
    import numba

    available = numba.config.NUMBA_NUM_THREADS
    if scenario.run.threads <= available:
        return scenario
    log(f"run.threads = {scenario.run.threads} > {available} available: using {available}")
    return scenario.with_changes(run={"threads": available})


def prepare_bed(
    scenario: BucketScenario,
    folder: Path,
    progress: bool = False,
    log=print,
    same_bucket: bool = True,
) -> Bed:
    """The calibrated bed in ``folder``: read from its ``bed.npz`` when it was made for the same
    formation, bin and seed (and bucket, which sizes the bin, unless ``same_bucket`` is False:
    a shared bed of a comparison), else deposited, calibrated and saved there."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    scenario = with_available_threads(scenario, log)
    key = json.dumps(scenario.bed_key(), sort_keys=True)
    bed_file, key_file = folder / "bed.npz", folder / "bed.json"
    saved = _read_json(key_file, log) if bed_file.exists() else None
    if saved is not None:
        wanted = scenario.bed_key()
        if not same_bucket:
            saved.pop("bucket", None)
            wanted.pop("bucket", None)
        if saved == json.loads(json.dumps(wanted)):
            return Bed.load(bed_file)
    shape = bucket_shape(scenario)
    lo, hi = bin_box(scenario, shape)
    started = time.perf_counter()
    packing_file = packing_path(scenario, folder.parent / "packings")
    if packing_file.exists():
        packing = Packing.load(packing_file)
    else:
        packing = deposit(
            scenario.formation,
            lo,
            hi,
            seed=scenario.run.seed,
            threads=scenario.run.threads,
            progress=progress,
        )
        packing.save(packing_file)
    bed = build_bed(
        scenario.formation,
        lo,
        hi,
        seed=scenario.run.seed,
        packing=packing,
        calibration_region_m=scenario.calibration_region_m,
        threads=scenario.run.threads,
        progress=progress,
        log=log,
    )
    log(
        f"bed: {len(bed.radius)} particles, surface at {bed.surface_z_m:.2f} m, "
        f"{time.perf_counter() - started:.0f} s"
    )
    bed.save(bed_file)
    write_text(key_file, key)
    return bed


def _read_json(path: Path, log) -> dict | None:
    """A JSON record of the run folder, or None when it is missing or torn (it is then made
    again: from the checkpoint for a summary, from zero for the wall time)."""
    try:
        value = json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (ValueError, UnicodeDecodeError) as err:
        log(f"{path} is damaged ({err}); it will be made again")
        return None
    return value if isinstance(value, dict) else None


def packing_path(scenario: BucketScenario, folder: Path) -> Path:
    """Where the gravity deposit of a scenario's bed is kept: one per formation (up to its
    bulk density, which the calibration sets), bin, bucket size and seed, shared by the run
    folders beside it (e.g. the six densities of the validation)."""
    key = scenario.bed_key()
    key["formation"] = {k: v for k, v in key["formation"].items() if k != "bulk_density_kg_per_m3"}
    key.pop("calibration_region_m")
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    return Path(folder) / f"packing_seed{scenario.run.seed}_{digest}.npz"


def build_simulation(scenario: BucketScenario, bed: Bed, shape: BucketShape, path: DragPath):
    """The drag simulation: the bed in its bin, the bucket (body and lip) on its path."""
    spec = scenario.formation
    motion = path.motion()
    meshes = [
        TriangleMesh(part.vertices, part.faces, name=name, motion=motion, model=spec.bucket_model())
        for name, part in (("bucket", shape.body), ("bucket_lip", shape.lip))
    ]
    return Simulation(
        bed.position,
        bed.radius,
        bed.particle_density_kg_per_m3,
        ball_model=spec.ball_model(),
        velocity=bed.velocity,
        planes=box_walls(bed.bin_lo, bed.bin_hi),
        meshes=meshes,
        time_step_safety=scenario.run.time_step_safety,
        threads=scenario.run.threads,
    )


def bucket_state(sim: Simulation, path: DragPath, previous_speed: float, interval: float):
    forces = sim.boundary_forces()
    velocity = path.velocity(sim.time)
    return BucketState(
        time_s=sim.time,
        drag_distance_m=path.drag_distance(sim.time),
        rotation=path.rotation,
        lip_position_m=path.lip_position(sim.time),
        velocity_m_per_s=velocity,
        acceleration_m_per_s2=(velocity[0] - previous_speed) / interval,
        body_force_n=np.asarray(forces["bucket"][0]),
        lip_force_n=np.asarray(forces["bucket_lip"][0]),
        boundary_work_j=float(sim.boundary_work.sum()),
    )


def escaped_count(sim: Simulation, lo, hi) -> int:
    """Particles outside the bin's walls or below its floor (the walls should hold them all)."""
    x = sim.position
    r = sim.radius
    outside = (x[:, 0] + r < lo[0]) | (x[:, 0] - r > hi[0]) | (x[:, 1] + r < lo[1])
    outside |= (x[:, 1] - r > hi[1]) | (x[:, 2] + r < lo[2])
    return int(outside.sum())


class _Outputs:
    """CSV rows and VTK frames of one run folder."""

    def __init__(self, folder: Path, sim: Simulation):
        self.folder = folder
        self.csv = TimeSeriesCsv(folder / "timeseries.csv", COLUMNS)
        self.frames: dict[str, list[tuple[float, str]]] = {"particles": [], "bucket": []}
        for kind, frames in self.frames.items():
            for existing in sorted(folder.glob(f"{kind}_*.vtp")):
                step = int(existing.stem.split("_")[-1])
                if step <= sim.step_count:
                    frames.append((step * sim.dt, existing.name))

    def snapshot(self, sim: Simulation, in_bucket: np.ndarray) -> None:
        name = f"particles_{sim.step_count:09d}.vtp"
        write_particles_vtk(
            self.folder / name,
            sim.position,
            sim.radius,
            {"velocity": sim.velocity, "in_bucket": in_bucket.astype(float)},
        )
        self.frames["particles"].append((sim.time, name))
        vertices, faces, mesh_index = sim.mesh_surface()
        mesh_name = f"bucket_{sim.step_count:09d}.vtp"
        write_mesh_vtk(self.folder / mesh_name, vertices, faces, {"part": mesh_index})
        self.frames["bucket"].append((sim.time, mesh_name))
        for kind, frames in self.frames.items():
            write_pvd(self.folder / f"{kind}.pvd", frames)


def _every(seconds: float, dt: float) -> int:
    return max(1, round(seconds / dt)) if seconds > 0 else 0


def run_bucket_fill(
    scenario: BucketScenario,
    out_dir: str | Path,
    *,
    progress: bool = True,
    fresh: bool = False,
    log=print,
    bed_folder: str | Path | None = None,
) -> dict:
    """Run (or resume, or return the finished) bucket-fill run ``out_dir/<run.name>``.

    ``bed_folder``: where the formation bed is kept (default: the run folder); runs that share
    one (a bucket comparison) drag through the same bed."""
    folder = Path(out_dir) / scenario.run.name
    folder.mkdir(parents=True, exist_ok=True)
    log = _logging_to(folder / "run.log", log)
    saved = folder / "scenario.toml"
    summary_file = folder / "summary.json"
    checkpoint = folder / "checkpoint.npz"
    if saved.exists() and not fresh:
        previous = parse_scenario(saved.read_text(), scenario.source_dir, str(saved))
        if previous.with_changes(run={"threads": 1}) != scenario.with_changes(run={"threads": 1}):
            raise ConfigError(
                f"{folder} holds a run of a different scenario; use another --out or --fresh"
            )
        finished = _read_json(summary_file, log)
        if finished is not None:
            return finished
    started = time.perf_counter()
    scenario = with_available_threads(scenario, log)
    shape = bucket_shape(scenario)
    wall_file = folder / "wall_time.json"  # wall time of earlier segments of a resumed run
    if fresh or not checkpoint.exists():
        for stale in ("timeseries.csv", "checkpoint.npz", "summary.json", "wall_time.json"):
            (folder / stale).unlink(missing_ok=True)
        for stale in [*folder.glob("particles_*.vtp"), *folder.glob("bucket_*.vtp")]:
            stale.unlink()
    write_text(saved, scenario.to_toml())
    shape.write_stl(folder / "bucket.stl")
    if bed_folder:
        bed = prepare_bed(scenario, Path(bed_folder), progress, log, same_bucket=False)
    else:
        bed = prepare_bed(scenario, folder, progress, log)
    path = drag_path(
        scenario.drag,
        shape.length_m,
        bed.bin_lo,
        bed.bin_hi,
        bed.surface_z_m,
        shape.surface.vertices,
    )
    resumed = checkpoint.exists()
    earlier = float((_read_json(wall_file, log) or {}).get("wall_time_s", 0.0))

    def save_checkpoint() -> None:
        sim.save_checkpoint(checkpoint)
        elapsed = earlier + time.perf_counter() - started
        write_json(wall_file, {"wall_time_s": elapsed, "step": sim.step_count})
        log(
            f"checkpoint at t = {sim.time:.2f} of {path.end_time_s:.2f} s, drag "
            f"{path.drag_distance(sim.time):.1f} m, {elapsed:.0f} s of wall time"
        )

    if resumed:
        sim = Simulation.load_checkpoint(checkpoint, threads=scenario.run.threads)
        series = folder / "timeseries.csv"
        last_kept = truncate_csv_after_step(series, sim.step_count)
        measured_every = _every(scenario.run.measure_every_s, sim.dt)
        check_series_reaches(series, last_kept, sim.step_count, measured_every)
        log(f"resumed at t = {sim.time:.2f} s")
    else:
        sim = build_simulation(scenario, bed, shape, path)
    outputs = _Outputs(folder, sim)
    settings = scenario.run
    measure_steps = _every(settings.measure_every_s, sim.dt)
    snapshot_steps = _every(settings.snapshot_every_s, sim.dt)
    checkpoint_steps = _every(settings.checkpoint_every_s, sim.dt)
    end_step = math.ceil(path.end_time_s / sim.dt)
    interval = measure_steps * sim.dt
    bulk = scenario.formation.bulk_density_kg_per_m3
    bucket_mass = float(scenario.bucket.get("mass_kg", 37000.0))

    def record() -> None:
        state = bucket_state(sim, path, path.velocity(sim.time - interval)[0], interval)
        row = measure(
            state,
            shape,
            sim.position,
            sim.radius,
            sim.mass,
            bed.particle_density_kg_per_m3,
            bulk,
            bucket_mass,
            scenario.formation.bucket_friction,
            settings.alpha,
        )
        row.update(
            step=sim.step_count,
            particles=len(sim.radius),
            escaped=escaped_count(sim, bed.bin_lo, bed.bin_hi),
            max_speed_m_per_s=sim.max_speed(),
        )
        outputs.csv.append(row)

    def snapshot() -> None:
        from dragline_sim.bucket.geometry import to_bucket_frame

        local = to_bucket_frame(sim.position, path.rotation, path.lip_position(sim.time))
        outputs.snapshot(sim, shape.region.contains(local))

    from tqdm import tqdm

    if not resumed:
        record()
        if snapshot_steps:
            snapshot()
    bar = tqdm(
        total=end_step,
        initial=sim.step_count,
        desc=settings.name,
        unit="step",
        disable=not progress,
    )
    try:
        with bar:
            while sim.step_count < end_step:
                target = min(end_step, (sim.step_count // measure_steps + 1) * measure_steps)
                k = target - sim.step_count
                sim.step(k)
                bar.update(k)
                record()
                if snapshot_steps and sim.step_count % snapshot_steps < measure_steps:
                    snapshot()
                if checkpoint_steps and sim.step_count % checkpoint_steps < measure_steps:
                    save_checkpoint()
    finally:
        outputs.csv.close()
    save_checkpoint()
    wall = earlier + time.perf_counter() - started
    summary = summarize(folder, scenario, shape, bed, sim, wall)
    summary["resumed"] = resumed
    write_json(summary_file, summary)
    write_summary_markdown(folder / "summary.md", summary)
    from dragline_sim.bucket.plots import plot_run

    plot_run(folder)
    return summary


def read_timeseries(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in (rows[0] if rows else {})}


def distance_to_fraction(distance: np.ndarray, payload: np.ndarray, fraction: float) -> float:
    """First drag distance (m) at which the payload reaches ``fraction`` of its final value."""
    if len(payload) == 0 or payload[-1] <= 0:
        return math.nan
    reached = np.nonzero(payload >= fraction * payload[-1])[0]
    return float(distance[reached[0]])


def summarize(folder: Path, scenario, shape: BucketShape, bed: Bed, sim: Simulation, wall):
    series = read_timeseries(folder / "timeseries.csv")
    payload_t = series["payload_t"]
    final = float(payload_t[-1])
    energy = float(series["drag_energy_contact_j"][-1])
    dragging = series["drag_distance_m"] > 0
    return {
        "name": scenario.run.name,
        "seed": scenario.run.seed,
        "bulk_density_kg_per_m3": scenario.formation.bulk_density_kg_per_m3,
        "particle_density_kg_per_m3": bed.particle_density_kg_per_m3,
        "calibrated_bulk_density_kg_per_m3": bed.calibration[-1].bulk_density_kg_per_m3,
        "calibration_iterations": len(bed.calibration),
        "particles": int(len(sim.radius)),
        "escaped": int(series["escaped"][-1]),
        "dt_s": sim.dt,
        "steps": sim.step_count,
        "drag_distance_m": float(series["drag_distance_m"][-1]),
        "payload_t": final,
        "fill_factor": float(series["fill_factor"][-1]),
        "rated_capacity_m3": shape.rated_capacity_m3,
        "distance_to_90pct_payload_m": distance_to_fraction(
            series["drag_distance_m"], payload_t, 0.9
        ),
        "mean_drag_force_contact_n": float(np.mean(series["drag_force_contact_n"][dragging]))
        if dragging.any()
        else math.nan,
        "mean_drag_force_formula_n": float(np.mean(series["drag_force_formula_n"][dragging]))
        if dragging.any()
        else math.nan,
        "drag_energy_contact_j": energy,
        "drag_energy_formula_j": float(series["drag_energy_formula_j"][-1]),
        "drag_energy_per_tonne_j_per_t": energy / final if final > 0 else math.nan,
        "max_zone_density_kg_per_m3": {
            name.split("_")[1]: float(series[name].max())
            for name in series
            if name.startswith("zone_")
        },
        "radius_scale": scenario.formation.radius_scale,
        "stiffness_scale": scenario.formation.stiffness_scale,
        "wall_time_s": wall,
        "folder": str(folder),
    }


def write_summary_markdown(path: Path, s: dict) -> None:
    lines = [
        f"# Bucket-fill run `{s['name']}`",
        "",
        f"- formation bulk density {s['bulk_density_kg_per_m3']:.0f} kg/m^3 (bed calibrated to "
        f"{s['calibrated_bulk_density_kg_per_m3']:.0f} in {s['calibration_iterations']} "
        f"measurements; particle density {s['particle_density_kg_per_m3']:.0f} kg/m^3)",
        f"- {s['particles']} particles (radius scale {s['radius_scale']}, stiffness scale "
        f"{s['stiffness_scale']}), {s['escaped']} outside the bin at the end",
        f"- drag of {s['drag_distance_m']:.1f} m: payload {s['payload_t']:.1f} t, fill factor "
        f"{s['fill_factor']:.2f} of {s['rated_capacity_m3']:.1f} m^3",
        f"- 90 % of the final payload after {s['distance_to_90pct_payload_m']:.1f} m",
        f"- mean drag force: {s['mean_drag_force_contact_n'] / 1e3:.0f} kN from the contact "
        f"forces, {s['mean_drag_force_formula_n'] / 1e3:.0f} kN from eq. 3.36",
        f"- drag energy: {s['drag_energy_contact_j'] / 1e6:.2f} MJ from the contact forces "
        f"({s['drag_energy_per_tonne_j_per_t'] / 1e3:.1f} kJ/t), "
        f"{s['drag_energy_formula_j'] / 1e6:.2f} MJ from eq. 3.37",
        f"- wall time {s['wall_time_s']:.0f} s",
        "",
        "Plots: `filling_curve.png`, `forces.png`, `zones.png`. ParaView: open "
        "`particles.pvd` and `bucket.pvd`.",
        "",
    ]
    write_text(path, "\n".join(lines))


def run_from_toml(
    scenario_toml: str, source_dir: str, out_dir: str, bed_folder: str | None = None
) -> dict:
    """One run of a sweep, from the scenario's TOML text (top level, so that worker processes
    can import it); returns its summary. It runs on the Numba threads the sweep gives it
    (``run_sweep(threads_per_task=...)``), not the scenario's ``run.threads``."""
    import numba

    scenario = parse_scenario(scenario_toml, Path(source_dir))
    scenario = scenario.with_changes(run={"threads": numba.get_num_threads()})
    return run_bucket_fill(
        scenario, out_dir, progress=False, log=lambda _msg: None, bed_folder=bed_folder
    )


def run_bucket_sweep(tasks, results_path: str | Path, fn=None, **options) -> list[dict]:
    """:func:`dragline_sim.sweep.run_sweep` over bucket runs (``fn`` default
    :func:`run_from_toml`). The run folders are the record of what ran (each checks its own
    scenario and returns a finished run at once), so a results file whose finished tasks were
    recorded with other parameters (an older scenario format) is set aside as ``.stale`` and
    rebuilt from them; a run folder of a really different scenario then fails its task with
    that message."""
    from dragline_sim.sweep import run_sweep

    fn = fn or run_from_toml
    results_path = Path(results_path)
    try:
        return run_sweep(fn, tasks, results_path, **options)
    except ConfigError as err:
        if "already finished" not in str(err):
            raise
        results_path.replace(results_path.with_name(results_path.name + ".stale"))
        return run_sweep(fn, tasks, results_path, **options)
