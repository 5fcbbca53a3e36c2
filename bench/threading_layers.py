"""Steps per second of the engine under each Numba threading layer (and one thread).

    .venv/bin/python bench/threading_layers.py [--particles 1500] [--steps 2000]

Each layer runs in its own process (the layer is fixed at a process's first parallel call),
settling the comparison bed of dragline_sim.peers.compare at 2 threads. Run it once on a quiet
machine and once with another job on the second core: the layers differ most under load.
Ends with one JSON line {layer: steps_per_s}.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = """
import sys, time
from dataclasses import replace
from dragline_sim.peers.compare import ComparisonSetup, engine_simulation, initial_bed
setup = replace(ComparisonSetup(), particles=int(sys.argv[1]), threads=int(sys.argv[3]))
sim = engine_simulation(setup, initial_bed(setup)[0])
sim.step(10)
started = time.perf_counter()
sim.step(int(sys.argv[2]))
print(int(sys.argv[2]) / (time.perf_counter() - started))
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--particles", type=int, default=1500)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args(argv)
    results = {}
    for layer, threads in (("omp", 2), ("workqueue", 2), ("tbb", 2), ("one_thread", 1)):
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        if layer != "one_thread":
            env["NUMBA_THREADING_LAYER"] = layer
        out = subprocess.run(
            [sys.executable, "-c", PROBE, str(args.particles), str(args.steps), str(threads)],
            capture_output=True, text=True, env=env,
        )  # fmt: skip
        if out.returncode != 0:
            print(f"[bench] {layer}: not available ({out.stderr.strip().splitlines()[-1]})")
            continue
        results[layer] = float(out.stdout.strip().splitlines()[-1])
        print(f"[bench] {layer}: {results[layer]:.0f} steps/s", flush=True)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
