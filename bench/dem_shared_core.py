"""Steps per second of a 2-thread engine run alone and beside a process that keeps one core
busy (a user running two things at once; issue 22's "shared cores").

    .venv/bin/python bench/dem_shared_core.py [--particles 19000] [--steps 800]

The engine first settles a bed (the set-up of ``dragline_sim.peers.compare``, from its loose
lattice, ``--settle-steps``), so that the timed steps have contacts; then each measurement
runs in its own process (the threading layer and its wait policy are fixed at a process's
first parallel call) on that bed, rows sorted spatially. The busy process is a pure-Python
loop. With N cores and a busy one, a run that loses no more than the lost core's share keeps
(N - 1) / N of its quiet rate: 0.5 on this 2-core machine. Variants: the engine's default
(OpenMP passive waits, set by ``dragline_sim.dem``), libgomp's own default (spin-waits, what
the engine had before: ``DRAGLINE_OMP_DEFAULT_WAIT=1``), and Numba's workqueue layer; and one
thread. Run on an otherwise quiet machine. Ends with one JSON line: per variant, quiet and
shared steps/s and their ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SETTLE = """
import sys
from dataclasses import replace
import numpy as np
from dragline_sim.peers.compare import ComparisonSetup, engine_simulation, initial_bed
setup = replace(ComparisonSetup(), particles=int(sys.argv[1]), threads=2)
sim = engine_simulation(setup, initial_bed(setup)[0])
sim.step(int(sys.argv[2]))
np.save(sys.argv[3], sim.position)
"""

PROBE = """
import sys, time
from dataclasses import replace
import numpy as np
from dragline_sim.peers.compare import ComparisonSetup, engine_simulation
bed = np.load(sys.argv[1])
setup = replace(ComparisonSetup(), particles=len(bed), threads=int(sys.argv[3]),
                spatial_sort_every=20)
sim = engine_simulation(setup, bed)
sim.step(20)
started = time.perf_counter()
sim.step(int(sys.argv[2]))
print(int(sys.argv[2]) / (time.perf_counter() - started))
"""

HOG = "while True:\n    pass\n"

#: name -> (threads, environment on top of the caller's)
VARIANTS = {
    "default (passive waits)": (2, {}),
    "libgomp default wait (before)": (2, {"DRAGLINE_OMP_DEFAULT_WAIT": "1"}),
    "workqueue layer": (2, {"NUMBA_THREADING_LAYER": "workqueue"}),
    "one thread": (1, {}),
}


def _python(code: str, *args: str, env: dict[str, str] | None = None) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})},
    )  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1])
    return out.stdout.strip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--particles", type=int, default=19_000)
    parser.add_argument("--settle-steps", type=int, default=20_000)
    parser.add_argument("--steps", type=int, default=800)
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    args = parser.parse_args(argv)
    if min(args.particles, args.settle_steps, args.steps) < 1:
        parser.error("counts must be positive")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        bed = str(Path(tmp) / "bed.npy")
        print(f"[bench] settling {args.particles} spheres ({args.settle_steps} steps)", flush=True)
        _python(SETTLE, str(args.particles), str(args.settle_steps), bed)
        for name in args.variants:
            threads, env = VARIANTS[name]
            quiet = float(_python(PROBE, bed, str(args.steps), str(threads), env=env))
            hog = subprocess.Popen([sys.executable, "-c", HOG])
            try:
                time.sleep(0.5)
                shared = float(_python(PROBE, bed, str(args.steps), str(threads), env=env))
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
