"""Rolling resistance and contact-area cohesion in this engine against LIGGGHTS 3.8 (issue 21).

    .venv/bin/python bench/dem_effects_vs_liggghts.py                    # 20,000 spheres
    .venv/bin/python bench/dem_effects_vs_liggghts.py --particles 3000 --settle-steps 30000

The engine settles a bed (the comparison set-up of bench/dem_vs_liggghts.py, dry law); then a
flat blade is pushed through that bed in both codes, from the same bed file, once for each
case: dry, LIGGGHTS's ``rolling_friction epsd2`` (the engine's ``rolling_model="epsd2"``), the
engine's type-C rolling resistance at the same mu_r (against LIGGGHTS's epsd2: how far the two
definitions differ), and ``cohesion sjkr`` at two energy densities (the engine's
``cohesion_energy_density``). Prints, per case, both codes' mean drag force over the second half
of the push and the engine/LIGGGHTS ratio in each window of it, and ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dragline_sim.dem.analysis import bed_height  # noqa: E402
from dragline_sim.peers.compare import (  # noqa: E402
    ComparisonSetup,
    compare_blade,
    engine_settle,
    initial_bed,
    window_ratios,
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=20_000)
    parser.add_argument("--settle-steps", type=int, default=50_000)
    parser.add_argument("--rolling-friction", type=float, default=0.3, help="mu_r (-)")
    parser.add_argument(
        "--cohesion", type=float, nargs="+", default=[3.0e5, 1.0e6],
        help="SJKR cohesion energy densities k_c (J/m^3)",
    )  # fmt: skip
    parser.add_argument("--no-rolling", action="store_true", help="skip the rolling cases")
    parser.add_argument("--windows", type=int, default=4, help="windows of the blade's push")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--workdir", type=Path, default=None)
    args = parser.parse_args(argv)

    setup = replace(
        ComparisonSetup(), particles=args.particles, settle_steps=args.settle_steps,
        threads=args.threads, spatial_sort_every=20, blade_width_fraction=0.5,
        blade_depth_fraction=0.4,
    )  # fmt: skip
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="dem_effects_"))
    start, radius = initial_bed(setup)
    print(f"[bench] settling {setup.particles} spheres for {setup.settle_steps} steps (engine)")
    sim, settle_s = engine_settle(setup, start, progress=True)
    bed = sim.position[np.argsort(sim.particle_id)]  # input order, the same rows for both
    top = bed_height(bed, radius)
    print(f"[bench] settled in {settle_s:.1f} s, bed height {top:.4f} m")

    cases = {"dry": {}}
    if not args.no_rolling:
        cases[f"epsd2 mu_r={args.rolling_friction}"] = {"rolling": "epsd2"}
        cases[f"type C mu_r={args.rolling_friction} (LIGGGHTS epsd2)"] = {"rolling": "type_c"}
    cases.update({f"sjkr k_c={k:.3g}": {"cohesion": k} for k in args.cohesion})
    results = {}
    for name, case in cases.items():
        mu_r = args.rolling_friction if "rolling" in case else 0.0
        case_setup = replace(
            setup, rolling_friction=mu_r, cohesion_energy_density=case.get("cohesion", 0.0),
            rolling_model=case.get("rolling", "epsd2"),
        )  # fmt: skip
        folder = workdir / name.split()[0].replace(" ", "_") / str(len(results))
        result = compare_blade(case_setup, bed, top, folder, windows=args.windows)
        ratios = window_ratios(result)
        results[name] = {
            "engine_drag_N": result["engine_drag_N"],
            "liggghts_drag_N": result["liggghts_drag_N"],
            "ratio": result["engine_drag_N"] / result["liggghts_drag_N"],
            "window_ratios": [round(float(r), 4) for r in ratios],
            "worst_window": float(np.max(np.abs(ratios - 1.0))),
            "engine_wall_s": result["engine_wall_s"],
            "liggghts_loop_s": result["liggghts_loop_s"],
        }
        print(
            f"[bench] {name}: drag engine {result['engine_drag_N']:.3f} N, LIGGGHTS "
            f"{result['liggghts_drag_N']:.3f} N (ratio {results[name]['ratio']:.3f}); "
            f"windows of the second half: {', '.join(f'{r:.3f}' for r in ratios)}"
        )
    print(json.dumps({"particles": setup.particles, "bed_height_m": top, "cases": results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
