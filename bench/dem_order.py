"""Particle order and the engine's speed, beside LIGGGHTS 3.8 on the same bed file (issue 22).

    .venv/bin/python bench/dem_order.py                    # 20,000 spheres, about 8 minutes
    .venv/bin/python bench/dem_order.py --particles 4000 --settle-steps 10000 --steps 1000

LIGGGHTS settles a bed (the set-up of ``dragline_sim.peers.compare``: linear spring-dashpot,
walls and floor as planes); then both codes start from that bed file:

- at rest, ``--steps`` steps: the engine with the rows as read, shuffled into random memory
  order, and shuffled with ``spatial_sort_every`` (re-ordered by grid cell at rebuilds);
  LIGGGHTS on 1 and 2 ranks (it sorts its atoms every 1,000 steps by default);
- a flat blade pushed through the bed for ``--steps`` steps (the blade force read each step,
  as ``peers.compare.engine_blade`` does): the engine shuffled, without and with the sort;
  LIGGGHTS on 1 and 2 ranks.

Prints each figure as it goes and one JSON line at the end: particle-steps per second of every
run, and the ratios engine / LIGGGHTS's best.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dragline_sim.dem.boundaries import RigidMotion, TriangleMesh  # noqa: E402
from dragline_sim.peers import compare as peers  # noqa: E402
from dragline_sim.peers import liggghts  # noqa: E402


def _engine_rest(setup, position, steps: int) -> tuple[float, int]:
    sim = peers.engine_simulation(setup, position)
    sim.step(10)
    rebuilds = sim.rebuilds
    started = time.perf_counter()
    sim.step(steps)
    rate = len(position) * steps / (time.perf_counter() - started)
    return rate, sim.rebuilds - rebuilds


def _engine_blade(setup, position, blade, steps: int) -> tuple[float, int, float]:
    mesh = TriangleMesh(
        blade.corners(),
        np.array([[0, 1, 2], [0, 2, 3]]),
        name="blade",
        motion=RigidMotion(linear_velocity=(blade.speed_m_per_s, 0.0, 0.0)),
    )
    sim = peers.engine_simulation(setup, position, meshes=[mesh])
    total = np.zeros(3)
    started = time.perf_counter()
    for _ in range(steps):
        sim.step()
        total += sim.boundary_forces()["blade"][0]
    rate = len(position) * steps / (time.perf_counter() - started)
    return rate, sim.rebuilds, float(-total[0] / steps)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--particles", type=int, default=20_000)
    parser.add_argument("--settle-steps", type=int, default=50_000)
    parser.add_argument("--steps", type=int, default=5_000, help="timed steps of each run")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument(
        "--sort-every", type=int, default=20, help="rebuilds between re-orderings (engine)"
    )
    parser.add_argument("--workdir", type=Path, default=None, help="LIGGGHTS run folders")
    args = parser.parse_args(argv)
    if min(args.particles, args.settle_steps, args.steps, args.threads, args.sort_every) < 1:
        parser.error("counts must be positive")
    setup = replace(
        peers.ComparisonSetup(),
        particles=args.particles,
        settle_steps=args.settle_steps,
        bench_steps=args.steps,
        threads=args.threads,
    )
    sorted_setup = replace(setup, spatial_sort_every=args.sort_every)
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="dem_order_"))

    def say(msg: str) -> None:
        print(f"[order] {msg}", flush=True)

    start, _ = peers.initial_bed(setup)
    say(f"LIGGGHTS settles {setup.particles} spheres for {setup.settle_steps} steps (2 ranks)")
    bed, _ = peers.liggghts_run(setup, start, setup.settle_steps, workdir / "settle", ranks=2)
    shuffled = bed[np.random.default_rng(0).permutation(len(bed))]
    figures: dict = {"particles": len(bed), "steps": args.steps, "threads": args.threads,
                     "sort_every_rebuilds": args.sort_every}  # fmt: skip

    peers.engine_simulation(setup, bed[:500]).step(2)  # compile outside the timed runs
    for name, cfg, position in (
        ("rest_as_read", setup, bed),
        ("rest_shuffled", setup, shuffled),
        ("rest_shuffled_sorted", sorted_setup, shuffled),
    ):
        rate, rebuilds = _engine_rest(cfg, position, args.steps)
        figures[f"engine_{name}"] = rate
        say(f"engine {name}: {rate:.3g} particle-steps/s ({rebuilds} rebuilds)")
    for ranks in (1, 2):
        _, run = peers.liggghts_run(setup, bed, args.steps, workdir / f"rest{ranks}", ranks)
        rate = liggghts.particle_steps_per_s(len(bed), args.steps, run.loop_times_s[0])
        figures[f"liggghts_rest_{ranks}rank"] = rate
        say(f"LIGGGHTS at rest, {ranks} rank(s): {rate:.3g} particle-steps/s")

    blade = peers.flat_blade(setup, float(peers.bed_figures(bed, np.full(len(bed), setup.radius_m),
                                                        setup)["bed_height_m"]))  # fmt: skip
    travel = (args.steps + 0.5) * setup.blade_speed_m_per_s * setup.dt_s / setup.width
    blade_setup = replace(setup, blade_travel_fraction=travel)  # LIGGGHTS pushes --steps steps
    assert peers.blade_steps(blade_setup) == args.steps
    for name, cfg in (("blade_shuffled", setup), ("blade_shuffled_sorted", sorted_setup)):
        rate, rebuilds, drag = _engine_blade(cfg, shuffled, blade, args.steps)
        figures[f"engine_{name}"] = rate
        figures[f"engine_{name}_drag_N"] = drag
        say(f"engine {name}: {rate:.3g} particle-steps/s, {rebuilds} rebuilds, drag {drag:.3f} N")
    for ranks in (1, 2):
        _, force, run = peers.liggghts_blade(
            blade_setup, bed, blade, workdir / f"blade{ranks}", windows=1, ranks=ranks
        )
        rate = liggghts.particle_steps_per_s(len(bed), args.steps, max(run.loop_times_s))
        figures[f"liggghts_blade_{ranks}rank"] = rate
        say(f"LIGGGHTS blade, {ranks} rank(s): {rate:.3g} particle-steps/s")

    best_rest = max(figures["liggghts_rest_1rank"], figures["liggghts_rest_2rank"])
    best_blade = max(figures["liggghts_blade_1rank"], figures["liggghts_blade_2rank"])
    for name in ("rest_as_read", "rest_shuffled", "rest_shuffled_sorted"):
        figures[f"ratio_{name}"] = figures[f"engine_{name}"] / best_rest
    for name in ("blade_shuffled", "blade_shuffled_sorted"):
        figures[f"ratio_{name}"] = figures[f"engine_{name}"] / best_blade
    say(", ".join(f"{k} {v:.2f}" for k, v in figures.items() if k.startswith("ratio")))
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
