"""Where a DEM step's time goes: milliseconds per step in each compiled kernel.

    .venv/bin/python bench/dem_kernels.py [--particles 10000] [--settle-steps 30000]

Settles the comparison bed (dragline_sim.peers.compare) with the engine, then profiles 1,000
steps with cProfile (each kernel call is one C-level call, so its time is the kernel's).
Ends with one JSON line {function: ms_per_step, "particle_steps_per_s": ...}.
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
    args = parser.parse_args(argv)
    setup = replace(ComparisonSetup(), particles=args.particles, threads=args.threads)
    sim = engine_simulation(setup, initial_bed(setup)[0])
    sim.step(args.settle_steps)
    steps = 1000
    profile = cProfile.Profile()
    started = time.perf_counter()
    profile.runcall(sim.step, steps)
    elapsed = time.perf_counter() - started
    stats = pstats.Stats(profile).stats
    figures = {}
    for (file, _line, name), (_cc, _nc, own, _cum, _callers) in stats.items():
        if "dragline_sim" in file and own > 1e-3 * elapsed:
            figures[f"{Path(file).stem}.{name}"] = own / steps * 1e3
    figures["particle_steps_per_s"] = args.particles * steps / elapsed
    for name, value in sorted(figures.items(), key=lambda kv: -kv[1]):
        print(f"[bench] {name}: {value:.4g}")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
