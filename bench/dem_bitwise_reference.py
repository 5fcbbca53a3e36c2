"""Bitwise reference runs of the DEM engine: the same cases before and after a kernel refactor.

    .venv/bin/python bench/dem_bitwise_reference.py --write /tmp/ref   # from the old code
    .venv/bin/python bench/dem_bitwise_reference.py --check /tmp/ref   # from the new code

Each case builds a small simulation, runs it, saves every state array (positions, velocities,
spins, forces, torques, contact histories, facet slots, work accumulators), the energies and
the boundary resultants at a few points of the run, and a checkpoint half-way; ``--check``
reruns the cases, resumes each reference checkpoint, and compares everything with
``np.array_equal`` (NaN equal to NaN). Cases: a box of spheres against walls; a box mesh
moving and turning through a bed (face, edge and vertex contacts); rolling resistance on balls
and walls beside a mesh without it; JKR cohesion on balls and walls; the incremental normal
spring with the no-tension and slip-cut dashpots, friction on the total normal force, constant
stiffness and damping rates, with a servo lid; and a cloud without boundaries whose balls
have rolling resistance and cohesion at once. Prints one line per case and exits 1 on any
difference.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dragline_sim.dem.boundaries import RigidMotion, TriangleMesh, box_walls  # noqa: E402
from dragline_sim.dem.contact import LinearContactModel  # noqa: E402
from dragline_sim.dem.engine import _STATE_ARRAYS, Simulation  # noqa: E402
from dragline_sim.dem.insertion import lattice_positions  # noqa: E402

STEPS = 400  # per case, in chunks of CHUNK with a snapshot after each
CHUNK = 100
BOX_HI = (0.1, 0.1, 0.12)
RADIUS = 0.005

BALL = LinearContactModel(
    effective_modulus=2e7, stiffness_ratio=1.5, friction=0.5,
    normal_damping_ratio=0.1, shear_damping_ratio=0.1,
)  # fmt: skip
WALL = replace(BALL, friction=0.3)


def _bed(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A hcp lattice whose radii are 0.4 % above touching, spread by 0.4 % (some pairs overlap at
    once, some not), with random velocities and spins so that springs slide and turn."""
    rng = np.random.default_rng(seed)
    position = lattice_positions(RADIUS, np.zeros(3), np.array(BOX_HI), "hcp")
    position = position[position[:, 2] < 0.06]
    n = len(position)
    radius = RADIUS * (1.004 + 0.004 * rng.uniform(-1.0, 1.0, n))
    velocity = 0.3 * rng.standard_normal((n, 3))
    spin = 30.0 * rng.standard_normal((n, 3))
    return position, radius, velocity, spin


def _box_mesh(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """A closed box of 12 outward triangles: faces, edges and vertices all reachable."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = [(x, y, z) for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])]
    v = np.array(corners)
    faces = np.array([
        [0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
        [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5],
    ])  # fmt: skip
    return v, faces


def _simulation(case: str) -> Simulation:
    position, radius, velocity, spin = _bed()
    common = dict(velocity=velocity, spin=spin, density=2500.0)
    if case == "box":
        return Simulation(position, radius, ball_model=BALL, wall_model=WALL,
                          planes=box_walls((0, 0, 0), BOX_HI), **common)  # fmt: skip
    if case == "mesh":
        vertices, faces = _box_mesh((-0.02, 0.03, 0.0), (0.0, 0.07, 0.04))
        blade = TriangleMesh(vertices, faces, name="blade", motion=RigidMotion(
            linear_velocity=(0.5, 0.0, 0.02), angular_velocity=(0.0, 0.0, 2.0),
            center=(-0.01, 0.05, 0.02)))  # fmt: skip
        return Simulation(position, radius, ball_model=BALL, wall_model=WALL, meshes=[blade],
                          planes=box_walls((0, 0, 0), BOX_HI), **common)  # fmt: skip
    if case == "rolling":
        ball = replace(BALL, rolling_friction=0.3, rolling_damping_ratio=0.3)
        wall = replace(WALL, rolling_friction=0.2, rolling_damping_ratio=0.2)
        planes = box_walls((0, 0, 0), BOX_HI, model=wall)
        planes[0] = replace(planes[0], model=WALL)  # the floor without rolling resistance
        vertices, faces = _box_mesh((0.03, 0.03, 0.058), (0.07, 0.07, 0.08))
        block = TriangleMesh(vertices, faces, name="block", model=replace(WALL, friction=0.6),
                             motion=RigidMotion(linear_velocity=(0.0, 0.0, -0.05),
                                                angular_velocity=(0.0, 0.0, 3.0),
                                                center=(0.05, 0.05, 0.07)))  # fmt: skip
        return Simulation(position, radius, ball_model=ball, wall_model=wall, planes=planes,
                          meshes=[block], **common)  # fmt: skip
    if case == "cohesion":
        ball = replace(BALL, surface_energy=2.0)
        wall = replace(WALL, surface_energy=1.0)
        return Simulation(position, radius, ball_model=ball, wall_model=wall,
                          planes=box_walls((0, 0, 0), BOX_HI), **common)  # fmt: skip
    if case == "modes":
        ball = LinearContactModel(
            normal_stiffness=2e4, shear_stiffness=1.5e4, friction=0.4,
            normal_damping_ratio=0.2, shear_damping_ratio=0.2, normal_damping_rate=5.0,
            shear_damping_rate=3.0, normal_spring="incremental", normal_dashpot="no_tension",
            shear_dashpot="slip_cut", friction_limit="total",
        )  # fmt: skip
        wall = replace(WALL, normal_spring="incremental", shear_dashpot="slip_cut")
        planes = box_walls((0, 0, 0), (0.1, 0.1, 0.062), top=True)
        planes[-1] = replace(planes[-1], servo_force_n=20.0, servo_gain_m_per_s_per_n=1e-3,
                             servo_max_speed_m_per_s=0.5)  # fmt: skip
        return Simulation(position, radius, ball_model=ball, wall_model=wall, planes=planes,
                          **common)  # fmt: skip
    if case == "free":  # no boundaries: rolling, cohesion and the incremental spring at once
        ball = replace(BALL, rolling_friction=0.2, rolling_damping_ratio=0.3, surface_energy=2.0,
                       normal_spring="incremental")  # fmt: skip
        return Simulation(position, radius, ball_model=ball, gravity=(0.0, 0.0, 0.0), **common)
    raise ValueError(case)


CASES = ("box", "mesh", "rolling", "cohesion", "modes", "free")


def _snapshot(sim: Simulation, tag: str, out: dict) -> None:
    for name in _STATE_ARRAYS:
        out[f"{tag}/{name}"] = np.array(getattr(sim, name))
    energies = sim.energies()
    out[f"{tag}/energies"] = np.array([energies[k] for k in sorted(energies)])
    force, moment = sim._body_resultants()
    out[f"{tag}/body_force"], out[f"{tag}/body_moment"] = force, moment
    out[f"{tag}/strain"] = sim.strain_energy()


def run_case(case: str, folder: Path) -> dict:
    """The case's snapshots; writes its mid-run checkpoint to ``folder``."""
    sim = _simulation(case)
    out: dict = {}
    _snapshot(sim, "0", out)
    for k in range(STEPS // CHUNK):
        sim.step(CHUNK)
        _snapshot(sim, str((k + 1) * CHUNK), out)
        if (k + 1) * CHUNK == STEPS // 2:
            sim.save_checkpoint(folder / f"{case}_checkpoint.npz")
    return out


def resume_case(case: str, folder: Path) -> dict:
    """Resume the reference checkpoint and run to the end, with the same snapshots."""
    sim = Simulation.load_checkpoint(folder / f"{case}_checkpoint.npz")
    out: dict = {}
    for k in range(STEPS // 2 // CHUNK, STEPS // CHUNK):
        sim.step(CHUNK)
        _snapshot(sim, str((k + 1) * CHUNK), out)
    return out


def _differences(ref: dict, new: dict) -> list[str]:
    """Arrays that differ; arrays the reference lacks (state added since it was written, such
    as ``particle_id``) are not compared."""
    bad = []
    for key, value in new.items():
        if key not in ref:
            continue
        old = ref[key]
        same = old.shape == value.shape and np.array_equal(
            old, value, equal_nan=np.issubdtype(value.dtype, np.floating)
        )
        if not same:
            detail = f"shape {old.shape} -> {value.shape}"
            if old.shape == value.shape and np.issubdtype(value.dtype, np.floating):
                ok = np.isfinite(old) & np.isfinite(value)
                scale = np.max(np.abs(old[ok])) if ok.any() else 0.0
                diff = np.max(np.abs(old[ok] - value[ok])) if ok.any() else 0.0
                detail = f"max |diff| {diff:.3g} of max |value| {scale:.3g}"
            bad.append(f"{key}: {detail}")
    return bad


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", type=Path, help="folder to write the references into")
    mode.add_argument("--check", type=Path, help="folder of references to compare against")
    parser.add_argument("--cases", nargs="*", default=list(CASES), choices=CASES)
    args = parser.parse_args(argv)
    failed = 0
    for case in args.cases:
        if args.write:
            args.write.mkdir(parents=True, exist_ok=True)
            out = run_case(case, args.write)
            np.savez(args.write / f"{case}.npz", **out)
            print(f"[reference] {case}: wrote {len(out)} arrays")
            continue
        with np.load(args.check / f"{case}.npz") as data:
            ref = {k: data[k] for k in data.files}
        scratch = args.check / "scratch"
        scratch.mkdir(exist_ok=True)
        new = run_case(case, scratch)
        bad = _differences(ref, new)
        bad += [f"resumed {b}" for b in _differences(ref, resume_case(case, args.check))]
        failed += bool(bad)
        verdict = "bitwise equal" if not bad else f"{len(bad)} arrays differ"
        print(f"[reference] {case}: {verdict} ({len(ref)} arrays, and the resumed run)")
        if case == args.cases[0]:
            added = sorted({k.split("/")[-1] for k in new} - {k.split("/")[-1] for k in ref})
            if added:
                print(f"    not in the references, not compared: {', '.join(added)}")
        for line in bad[:12]:
            print(f"    {line}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
