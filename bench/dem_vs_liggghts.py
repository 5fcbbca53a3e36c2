"""This DEM engine against LIGGGHTS 3.8, side by side on the same bed (issue 3's benchmark).

    .venv/bin/python bench/dem_vs_liggghts.py                      # full size: 40,000 spheres
    .venv/bin/python bench/dem_vs_liggghts.py --particles 1500 --settle-steps 30000 --quick
    .venv/bin/python bench/dem_vs_liggghts.py --shuffle --sort-every 20   # random row order

Prints the figures as it goes and ends with one JSON line: particles, steps,
engine/liggghts_1rank/liggghts_2rank particle-steps per second, ratio (engine / LIGGGHTS best),
packing fraction and coordination number of both settled beds, the blade drag force of both,
the engine's JIT compile time, peak memory per particle, and the throughput at about 10^6
particles (the settled bed tiled side by side; skipped with --quick).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dragline_sim.peers.compare import ComparisonSetup, compare  # noqa: E402

JIT_PROBE = """
import time
started = time.perf_counter()
import numpy as np
from dragline_sim.dem.boundaries import TriangleMesh, box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
model = LinearContactModel(normal_stiffness=1e4, friction=0.5, normal_damping_ratio=0.2)
blade = TriangleMesh(np.array([[0.05, 0, 0], [0.05, 0.1, 0], [0.05, 0.1, 0.1], [0.05, 0, 0.1]]),
                     np.array([[0, 1, 2], [0, 2, 3]]))
position = np.random.default_rng(0).uniform(0.01, 0.09, (50, 3))
sim = Simulation(position, 0.004, 2500.0, ball_model=model, planes=box_walls((0, 0, 0), (0.1,) * 3),
                 meshes=[blade])
sim.step(2)
print(time.perf_counter() - started)
"""

MILLION_PROBE = """
import json, resource, sys, time
import numpy as np
from dragline_sim.dem.boundaries import box_walls
from dragline_sim.dem.engine import Simulation
from dragline_sim.peers.compare import ComparisonSetup
setup = ComparisonSetup(**json.loads(sys.argv[1]))
tile = np.load(sys.argv[2])
tiles = int(sys.argv[3])
w = setup.width
offsets = [(a * w, b * w) for a in range(tiles) for b in range(tiles)]
position = np.concatenate([tile + np.array([dx, dy, 0.0]) for dx, dy in offsets])
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
sim = Simulation(position, setup.radius_m, setup.density_kg_per_m3,
                 ball_model=setup.engine_model(),
                 planes=box_walls((0, 0, 0), (tiles * w, tiles * w, 0.8)), dt=setup.dt_s,
                 threads=setup.threads, skin=setup.skin_m,
                 spatial_sort_every=setup.spatial_sort_every)
sim.step(5)
steps = int(sys.argv[4])
started = time.perf_counter()
sim.step(steps)
elapsed = time.perf_counter() - started
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
n = len(position)
print(json.dumps({"particles": n, "particle_steps_per_s": n * steps / elapsed,
                  "bytes_per_particle": (peak - base) * 1024 / n}))
"""


def _python(code: str, *args: str, env: dict | None = None) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code, *args],
        check=True,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})},
    )
    return out.stdout.strip().splitlines()[-1]


def jit_compile_seconds() -> float:
    """Import and first steps with an empty Numba cache: the compile time a user first waits."""
    with tempfile.TemporaryDirectory() as cache:
        return float(_python(JIT_PROBE, env={"NUMBA_CACHE_DIR": cache}))


def million(setup: ComparisonSetup, settled: np.ndarray, steps: int = 200) -> dict:
    tiles = int(np.ceil(np.sqrt(1_000_000 / len(settled))))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tile.npy"
        np.save(path, settled)
        config = {k: v for k, v in setup.__dict__.items()}
        return json.loads(
            _python(MILLION_PROBE, json.dumps(config), str(path), str(tiles), str(steps))
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--particles", type=int, default=40_000)
    parser.add_argument("--settle-steps", type=int, default=50_000)
    parser.add_argument("--steps", type=int, default=5_000, help="timed steps on the settled bed")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--workdir", type=Path, default=None, help="LIGGGHTS run folders")
    parser.add_argument("--quick", action="store_true", help="skip the 10^6 and JIT probes")
    parser.add_argument(
        "--shuffle", action="store_true", help="start both codes from the rows in random order"
    )
    parser.add_argument(
        "--sort-every", type=int, default=0,
        help="the engine re-orders its rows every this many rebuilds (0: never)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    setup = replace(
        ComparisonSetup(),
        particles=args.particles,
        settle_steps=args.settle_steps,
        bench_steps=args.steps,
        threads=args.threads,
        shuffle=args.shuffle,
        spatial_sort_every=args.sort_every,
    )
    if args.sort_every < 0:
        parser.error("--sort-every must be >= 0")
    started = time.perf_counter()
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="dem_vs_liggghts_"))
    figures = compare(
        setup,
        workdir,
        progress=sys.stderr.isatty(),
        log=lambda msg: print(f"[bench] {msg}", flush=True),
    )
    settled = figures.pop("engine_settled_position")
    if not args.quick:
        figures["jit_compile_s"] = jit_compile_seconds()
        print(f"[bench] JIT compile (empty cache): {figures['jit_compile_s']:.1f} s", flush=True)
        big = million(setup, settled)
        figures["million_particles"] = big["particles"]
        figures["million_particle_steps_per_s"] = big["particle_steps_per_s"]
        figures["bytes_per_particle"] = big["bytes_per_particle"]
        print(
            f"[bench] {big['particles']} particles: {big['particle_steps_per_s']:.3g} "
            f"particle-steps/s, {big['bytes_per_particle']:.0f} bytes/particle",
            flush=True,
        )
    figures["bench_wall_s"] = time.perf_counter() - started
    print(textwrap.shorten(f"[bench] LIGGGHTS runs in {workdir}", 200), flush=True)
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
