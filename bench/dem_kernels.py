"""Where a DEM step's time goes: milliseconds per step in each compiled kernel.

    .venv/bin/python bench/dem_kernels.py [--particles 10000] [--settle-steps 30000]
    .venv/bin/python bench/dem_kernels.py --triaxial [--threads 1]

Settles the comparison bed (dragline_sim.peers.compare) with the engine, then profiles 1,000
steps with cProfile (each kernel call is one C-level call, so its time is the kernel's).
With ``--triaxial``: one whole virtual triaxial test instead, the calibration sweep's work
(1,000 spheres, six servo walls, rolling resistance; the first stage-one point of the
committed dataset, E* = 0.81 GPa, mu = 1.13, k* = 1.77, mu_r = 0.14, at 1 MPa), where the
host side weighs more than in a large bed. Ends with one JSON line {function: ms_per_step,
"particle_steps_per_s": ...}.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dragline_sim.peers.compare import (  # noqa: E402
    ComparisonSetup,
    engine_simulation,
    initial_bed,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--particles", type=int, default=10_000)
    parser.add_argument("--settle-steps", type=int, default=30_000)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument(
        "--triaxial", action="store_true", help="profile one triaxial test (1,000 spheres)"
    )
    args = parser.parse_args(argv)
    if args.triaxial:
        return _triaxial(args.threads)
    setup = replace(ComparisonSetup(), particles=args.particles, threads=args.threads)
    sim = engine_simulation(setup, initial_bed(setup)[0])
    sim.step(args.settle_steps)
    steps = 1000
    profile = cProfile.Profile()
    started = time.perf_counter()
    profile.runcall(sim.step, steps)
    elapsed = time.perf_counter() - started
    _report(pstats.Stats(profile).stats, steps, elapsed, args.particles)
    return 0


def _report(stats: dict, steps: int, elapsed: float, particles: int) -> None:
    """Print each dragline_sim function's own time per step (ms) and the JSON line."""
    figures = {}
    for (file, _line, name), (_cc, _nc, own, _cum, _callers) in stats.items():
        if "dragline_sim" in file and own > 1e-3 * elapsed:
            figures[f"{Path(file).stem}.{name}"] = own / steps * 1e3
    figures["ms_per_step"] = elapsed / steps * 1e3
    figures["particle_steps_per_s"] = particles * steps / elapsed
    for name, value in sorted(figures.items(), key=lambda kv: -kv[1]):
        print(f"[bench] {name}: {value:.4g}")
    print(json.dumps(figures))


def _triaxial(threads: int) -> int:
    """Profile one triaxial test (consolidation and shear) of the sweep's default settings."""
    import numba

    from dragline_sim.triaxial.experiment import run_triaxial_test
    from dragline_sim.triaxial.settings import TriaxialSettings
    from dragline_sim.triaxial.specimen import make_specimen

    numba.set_num_threads(threads)
    settings = TriaxialSettings.from_mapping({"rolling_friction": 0.14})
    modulus, friction, ratio = 0.81e9, 1.13, 1.77
    # a 300-sphere test first, so that compilation is not profiled
    small = TriaxialSettings.from_mapping({"rolling_friction": 0.14, "particle_count": 300})
    run_triaxial_test(make_specimen(small, modulus, ratio), modulus, friction, ratio, 1e6, small)
    specimen = make_specimen(settings, modulus, ratio, seed=0)
    profile = cProfile.Profile()
    started = time.perf_counter()
    result = profile.runcall(run_triaxial_test, specimen, modulus, friction, ratio, 1e6, settings)
    elapsed = time.perf_counter() - started
    steps = result.consolidation_steps + result.curves.steps
    print(f"[bench] triaxial test: {steps} steps in {elapsed:.1f} s (profiled)")
    _report(pstats.Stats(profile).stats, steps, elapsed, settings.particle_count)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
