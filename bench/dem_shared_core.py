"""Steps per second of a 2-thread engine run alone and beside a process that keeps one core
busy (a user running two things at once; issue 22's "shared cores").

    .venv/bin/python bench/dem_shared_core.py [--particles 19000] [--steps 1500]

Each measurement runs in its own process (the threading layer and its wait policy are fixed
at a process's first parallel call). The busy process is a pure-Python loop. With N cores
and a busy one, a run that loses no more than the lost core's share keeps (N - 1) / N of its
quiet rate: 0.5 on this 2-core machine. Run on an otherwise quiet machine. Ends with one
JSON line: per variant, quiet and shared steps/s and their ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import sys, time
from dataclasses import replace
from dragline_sim.peers.compare import ComparisonSetup, engine_simulation, initial_bed
setup = replace(ComparisonSetup(), particles=int(sys.argv[1]), threads=2)
sim = engine_simulation(setup, initial_bed(setup)[0])
sim.step(20)
started = time.perf_counter()
sim.step(int(sys.argv[2]))
print(int(sys.argv[2]) / (time.perf_counter() - started))
"""

HOG = "while True:\n    pass\n"

#: name -> environment on top of the caller's: the engine's default, and what was tried
VARIANTS = {
    "default": {},
    "omp passive wait": {"OMP_WAIT_POLICY": "PASSIVE"},
    "workqueue layer": {"NUMBA_THREADING_LAYER": "workqueue"},
}


def _rate(particles: int, steps: int, env: dict[str, str]) -> float:
    out = subprocess.run(
        [sys.executable, "-c", PROBE, str(particles), str(steps)],
        capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT), **env},
    )  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1])
    return float(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--particles", type=int, default=19_000)
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    args = parser.parse_args(argv)
    _rate(args.particles, 10, {})  # fill the JIT cache first: compile time is not measured
    results = {}
    for name in args.variants:
        quiet = _rate(args.particles, args.steps, VARIANTS[name])
        hog = subprocess.Popen([sys.executable, "-c", HOG])
        try:
            time.sleep(0.5)
            shared = _rate(args.particles, args.steps, VARIANTS[name])
        finally:
            hog.kill()
            hog.wait()
        results[name] = {"quiet": quiet, "shared": shared, "ratio": shared / quiet}
        print(f"[bench] {name}: quiet {quiet:.0f} steps/s, one core busy {shared:.0f} "
              f"steps/s, ratio {shared / quiet:.2f}", flush=True)  # fmt: skip
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
