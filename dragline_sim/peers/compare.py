"""Side-by-side runs of this engine and LIGGGHTS 3.8 on the same bed (issue: DEM engine).

Both codes start from the same sphere centres (a jittered loose lattice written as a LAMMPS data
file for LIGGGHTS), with the same ``hooke/stiffness`` contact law (see
docs/liggghts_contact_mapping.md), time step, walls and gravity:

1. settle the bed under gravity for ``settle_steps``; compare packing fraction and mean
   coordination number in the bed's core;
2. time ``bench_steps`` steps on each settled bed (LIGGGHTS on 1 and on 2 MPI ranks);
3. push a flat blade through the engine's settled bed (both codes start from that bed, without
   contact history) and compare the time-averaged horizontal force.

``bench/dem_vs_liggghts.py`` runs the full size; ``test/sim/peers`` runs a CI-sized setup.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dragline_sim.dem.analysis import bed_height, coordination_number, packing_fraction
from dragline_sim.dem.boundaries import RigidMotion, TriangleMesh, box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.insertion import lattice_positions
from dragline_sim.peers import liggghts


@dataclass(frozen=True)
class ComparisonSetup:
    """The shared set-up (SI units). ``box_width_m`` defaults to 0.4 m scaled with sqrt(N/40000)
    so that the bed height does not depend on the particle count."""

    particles: int = 40_000
    radius_m: float = 0.005
    density_kg_per_m3: float = 2500.0
    box_width_m: float | None = None
    normal_stiffness: float = 5.0e4
    shear_stiffness: float = 2.0e4
    normal_damping_rate: float = 3767.0  # 1/s: restitution 0.50 for a pair
    shear_damping_rate: float = 1883.5
    friction: float = 0.5
    dt_s: float = 2.0e-5
    skin_m: float = 0.001  # neighbour skin of both codes (LIGGGHTS: `neighbor 0.001 bin`)
    settle_steps: int = 50_000
    bench_steps: int = 5_000
    blade_speed_m_per_s: float = 0.5
    blade_depth_fraction: float = 0.25  # immersion as a fraction of the bed height
    blade_width_fraction: float = 0.8  # of the box width; keep the side gaps several diameters
    blade_travel_fraction: float = 0.5  # of the box length
    threads: int = 2
    seed: int = 0
    spatial_sort_every: int = 0  # the engine's particle re-ordering (Simulation's option)
    shuffle: bool = False  # start both codes from the lattice's rows in random order
    rolling_friction: float = 0.0  # mu_r, LIGGGHTS's epsd2 (the engine's rolling_model "epsd2")
    rolling_model: str = "epsd2"  # the engine's form; "type_c" to compare the definitions
    cohesion_energy_density: float = 0.0  # k_c (J/m^3), LIGGGHTS's sjkr (the engine's too)
    tangential_reduce: bool = False  # sjkr's tangential_reduce (cohesion_reduces_friction)

    @property
    def width(self) -> float:
        if self.box_width_m is not None:
            return self.box_width_m
        return 0.4 * math.sqrt(self.particles / 40_000)

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        w = self.width
        return np.zeros(3), np.array([w, w, 0.8])

    def engine_model(self) -> LinearContactModel:
        return LinearContactModel(
            normal_stiffness=self.normal_stiffness,
            shear_stiffness=self.shear_stiffness,
            normal_damping_rate=self.normal_damping_rate,
            shear_damping_rate=self.shear_damping_rate,
            friction=self.friction,
            shear_dashpot="slip_cut",
            friction_limit="total",
            rolling_friction=self.rolling_friction,
            rolling_model=self.rolling_model,
            cohesion_energy_density=self.cohesion_energy_density,
            cohesion_reduces_friction=self.tangential_reduce,
        )

    def liggghts_contact(self) -> liggghts.LiggghtsContact:
        return liggghts.LiggghtsContact(
            kn_N_per_m=self.normal_stiffness,
            kt_N_per_m=self.shear_stiffness,
            gamma_n_per_s=self.normal_damping_rate,
            gamma_t_per_s=self.shear_damping_rate,
            friction=self.friction,
            rolling_friction=self.rolling_friction,
            cohesion_energy_density=self.cohesion_energy_density,
            tangential_reduce=self.tangential_reduce,
        )


def initial_bed(setup: ComparisonSetup) -> tuple[np.ndarray, np.ndarray]:
    """Centres (N, 3) on a loose cubic lattice (gap 0.2 r) with a small horizontal jitter."""
    lo, hi = setup.box()
    r = setup.radius_m
    position = lattice_positions(r, lo, hi, "cubic", gap_m=0.2 * r, count=setup.particles)
    jitter = np.random.default_rng(setup.seed).uniform(-0.09 * r, 0.09 * r, (setup.particles, 2))
    position[:, :2] += jitter
    return position, np.full(setup.particles, r)


def bed_figures(position: np.ndarray, radius: np.ndarray, setup: ComparisonSetup) -> dict:
    """Packing fraction and coordination in the core: 4 r off walls, floor and surface."""
    r = setup.radius_m
    height = bed_height(position, radius)
    w = setup.width
    lo = np.array([4 * r, 4 * r, 4 * r])
    hi = np.array([w - 4 * r, w - 4 * r, height - 4 * r])
    inside = np.all((position >= lo) & (position <= hi), axis=1)
    return {
        "bed_height_m": float(height),
        "packing_fraction": float(packing_fraction(position, radius, lo, hi)),
        "coordination_number": float(
            coordination_number(position, radius, tolerance=1e-6, region=(lo, hi))
        ),
        "core_particles": int(inside.sum()),
    }


def engine_simulation(setup: ComparisonSetup, position: np.ndarray, meshes=()) -> Simulation:
    lo, hi = setup.box()
    return Simulation(
        position,
        setup.radius_m,
        setup.density_kg_per_m3,
        ball_model=setup.engine_model(),
        planes=box_walls(lo, hi),
        meshes=list(meshes),
        dt=setup.dt_s,
        threads=setup.threads,
        skin=setup.skin_m,
        spatial_sort_every=setup.spatial_sort_every,
    )


def engine_settle(setup: ComparisonSetup, position: np.ndarray, progress: bool = False):
    """Settle with this engine; returns (Simulation, stepping wall time in s)."""
    sim = engine_simulation(setup, position)
    sim.step(10)  # compile outside the timed loop
    started = time.perf_counter()
    sim.run(setup.settle_steps - 10, progress=progress, description="engine settle")
    return sim, time.perf_counter() - started


def engine_throughput(setup: ComparisonSetup, sim: Simulation) -> float:
    """Particle-steps per second over ``bench_steps`` steps of a settled bed."""
    sim.step(10)
    started = time.perf_counter()
    sim.step(setup.bench_steps)
    return setup.particles * setup.bench_steps / (time.perf_counter() - started)


def _data_file(workdir: Path, setup: ComparisonSetup, position: np.ndarray) -> str:
    lo, hi = setup.box()
    liggghts.write_data_file(
        workdir / "bed.data", position, setup.radius_m, setup.density_kg_per_m3, lo, hi
    )
    return "bed.data"


def liggghts_run(
    setup: ComparisonSetup, position: np.ndarray, steps: int, workdir: Path, ranks: int = 1
) -> tuple[np.ndarray, liggghts.LiggghtsRun]:
    """Run the settle deck for ``steps`` from ``position``; returns (final centres, run)."""
    workdir.mkdir(parents=True, exist_ok=True)
    lo, hi = setup.box()
    script = liggghts.settle_script(
        data_file=_data_file(workdir, setup, position),
        box_lo=lo,
        box_hi=hi,
        contact=setup.liggghts_contact(),
        dt_s=setup.dt_s,
        steps=steps,
        thermo_every=max(1, steps // 10),
        neighbor_skin_m=setup.skin_m,
        ranks=ranks,
    )
    run = liggghts.run_liggghts(script, workdir, ranks=ranks)
    _ids, final, _radius, _velocity = liggghts.read_last_dump(workdir / "settled.dump")
    return final, run


def flat_blade(setup: ComparisonSetup, bed_top: float) -> liggghts.FlatBlade:
    """The comparison's blade for a bed whose surface is at ``bed_top`` (m)."""
    w = setup.width
    depth = setup.blade_depth_fraction * bed_top
    return liggghts.FlatBlade(
        width_m=setup.blade_width_fraction * w,
        height_m=bed_top,
        bottom_z_m=bed_top - depth,
        start_x_m=2.0 * setup.radius_m,
        centre_y_m=0.5 * w,
        speed_m_per_s=setup.blade_speed_m_per_s,
    )


def blade_steps(setup: ComparisonSetup) -> int:
    return int(setup.blade_travel_fraction * setup.width / (setup.blade_speed_m_per_s * setup.dt_s))


def engine_blade(
    setup: ComparisonSetup, position: np.ndarray, blade: liggghts.FlatBlade, windows: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """Push the blade with this engine; (window end times (K,), mean force (K, 3))."""
    corners = blade.corners()
    mesh = TriangleMesh(
        corners,
        np.array([[0, 1, 2], [0, 2, 3]]),
        name="blade",
        motion=RigidMotion(linear_velocity=(blade.speed_m_per_s, 0.0, 0.0)),
    )
    sim = engine_simulation(setup, position, meshes=[mesh])
    steps = blade_steps(setup)
    per_window = max(1, steps // windows)
    times, means = [], []
    for _ in range(windows):
        total = np.zeros(3)
        for _ in range(per_window):
            sim.step()
            total += sim.boundary_forces()["blade"][0]
        times.append(sim.time)
        means.append(total / per_window)
    return np.array(times), np.array(means)


def liggghts_blade(
    setup: ComparisonSetup,
    position: np.ndarray,
    blade: liggghts.FlatBlade,
    workdir: Path,
    windows: int = 20,
    ranks: int = 2,
):
    workdir.mkdir(parents=True, exist_ok=True)
    lo, hi = setup.box()
    steps = blade_steps(setup)
    liggghts.write_blade_stl(workdir / "blade.stl", blade)
    script = liggghts.blade_script(
        data_file=_data_file(workdir, setup, position),
        box_lo=lo,
        box_hi=hi,
        contact=setup.liggghts_contact(),
        blade=blade,
        dt_s=setup.dt_s,
        steps=windows * max(1, steps // windows),
        force_every=max(1, steps // windows),
        neighbor_skin_m=setup.skin_m,
        ranks=ranks,
    )
    run = liggghts.run_liggghts(script, workdir, ranks=ranks)
    t, force = liggghts.read_blade_force(workdir / "blade_force.txt")
    return t, force, run


def compare_blade(
    setup: ComparisonSetup, position: np.ndarray, bed_top: float, workdir: Path,
    windows: int = 20, ranks: int = 2,
) -> dict:  # fmt: skip
    """Push the blade through the bed ``position`` (both codes from it, no contact history)
    with ``setup``'s law, effects included; returns the engine's and LIGGGHTS's window means
    of the blade force ((K, 3) each, N), the window end times (s), the mean drag of each
    (:func:`mean_drag_force`) and the engine's wall time (s)."""
    blade = flat_blade(setup, bed_top)
    started = time.perf_counter()
    times, engine_force = engine_blade(setup, position, blade, windows)
    engine_s = time.perf_counter() - started
    _, lig_force, run = liggghts_blade(setup, position, blade, Path(workdir), windows, ranks)
    return {
        "time_s": times,
        "engine_force_N": engine_force,
        "liggghts_force_N": lig_force,
        "engine_drag_N": mean_drag_force(engine_force),
        "liggghts_drag_N": mean_drag_force(lig_force),
        "engine_wall_s": engine_s,
        "liggghts_loop_s": run.wall_time_s,
    }


def window_ratios(result: dict) -> np.ndarray:
    """Engine over LIGGGHTS horizontal blade force per window, over the second half of the push
    (the first windows hold the blade's entry, a few particles)."""
    engine, lig = result["engine_force_N"][:, 0], result["liggghts_force_N"][:, 0]
    half = len(engine) // 2
    return engine[half:] / lig[half:]


def mean_drag_force(force: np.ndarray) -> float:
    """Horizontal resistance (N, > 0) averaged over the second half of the push."""
    half = len(force) // 2
    return float(-np.mean(force[half:, 0]))


def compare(setup: ComparisonSetup, workdir: Path, progress: bool = False, log=print) -> dict:
    """Run the whole comparison; returns the figures (see bench/dem_vs_liggghts.py) and, under
    ``engine_settled_position``, the engine's settled bed (N, 3)."""
    workdir = Path(workdir)
    start, radius = initial_bed(setup)
    if setup.shuffle:  # the same rows for both codes, in random memory order
        start = start[np.random.default_rng(setup.seed).permutation(len(start))]
    log(f"settling {setup.particles} spheres for {setup.settle_steps} steps in both codes")
    sim, engine_settle_s = engine_settle(setup, start, progress)
    engine_bed = bed_figures(sim.position, sim.radius, setup)
    log(f"engine: {engine_settle_s:.1f} s, {engine_bed}")
    settled, run2 = liggghts_run(setup, start, setup.settle_steps, workdir / "settle", ranks=2)
    lig_bed = bed_figures(settled, radius, setup)
    log(f"liggghts (2 ranks): {run2.wall_time_s:.1f} s, {lig_bed}")

    engine_rate = engine_throughput(setup, sim)
    rates = {}
    for ranks in (1, 2):
        _, run = liggghts_run(
            setup, settled, setup.bench_steps, workdir / f"bench{ranks}", ranks=ranks
        )
        rates[ranks] = liggghts.particle_steps_per_s(
            setup.particles, setup.bench_steps, run.loop_times_s[0]
        )
    log(
        f"throughput: engine {engine_rate:.3g}, liggghts 1 rank {rates[1]:.3g}, "
        f"2 ranks {rates[2]:.3g} particle-steps/s"
    )

    blade = flat_blade(setup, engine_bed["bed_height_m"])
    _, engine_force = engine_blade(setup, sim.position, blade)
    _, lig_force, _ = liggghts_blade(setup, sim.position, blade, workdir / "blade")
    engine_drag, lig_drag = mean_drag_force(engine_force), mean_drag_force(lig_force)
    log(f"blade drag: engine {engine_drag:.3f} N, liggghts {lig_drag:.3f} N")

    return {
        "particles": setup.particles,
        "steps": setup.bench_steps,
        "settle_steps": setup.settle_steps,
        "threads": setup.threads,
        "engine_particle_steps_per_s": engine_rate,
        "liggghts_1rank_particle_steps_per_s": rates[1],
        "liggghts_2rank_particle_steps_per_s": rates[2],
        "ratio": engine_rate / max(rates.values()),
        "engine_settle_wall_s": engine_settle_s,
        "liggghts_2rank_settle_loop_s": run2.wall_time_s,
        "packing_fraction_engine": engine_bed["packing_fraction"],
        "packing_fraction_liggghts": lig_bed["packing_fraction"],
        "coordination_engine": engine_bed["coordination_number"],
        "coordination_liggghts": lig_bed["coordination_number"],
        "bed_height_engine_m": engine_bed["bed_height_m"],
        "bed_height_liggghts_m": lig_bed["bed_height_m"],
        "blade_force_engine_N": engine_drag,
        "blade_force_liggghts_N": lig_drag,
        "blade_depth_m": engine_bed["bed_height_m"] - blade.bottom_z_m,
        "setup": asdict(setup),
        "engine_settled_position": sim.position.copy(),
    }
