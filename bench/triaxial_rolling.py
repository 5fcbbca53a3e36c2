"""How rolling resistance raises the friction coefficient mu_f of a virtual triaxial specimen.

The thesis's Rangal formation has mu_f = 0.87 (Table 3.3); spheres without rolling resistance
stop near 0.5 whatever the contact friction (README, triaxial lab). This script runs one
specimen (1,000 spheres, the lab's defaults) at E* = 2.82 GPa, mu = 0.87, k* = 1 for each
rolling-resistance coefficient mu_r, at the thesis's confining pressures, and prints mu_f
(eq. 3.26, the mean over pressures), the Mohr-Coulomb angle and E_ym per mu_r, then one JSON
line. Resumable: finished points are kept in ``--results`` and skipped.

    .venv/bin/python bench/triaxial_rolling.py                       # mu_r 0, 0.1, 0.2, 0.4
    .venv/bin/python bench/triaxial_rolling.py --rolling 0.3 --pressures 1e6
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dragline_sim.sweep import Task, run_sweep
from dragline_sim.triaxial.experiment import run_triaxial_point


def point(rolling_friction: float, pressures_pa: list[float], seed: int) -> dict:
    return run_triaxial_point(
        2.82e9,
        0.87,
        1.0,
        pressures_pa,
        seed,
        rolling_friction=rolling_friction,
        rolling_damping_ratio=0.3 if rolling_friction > 0 else 0.0,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rolling", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.4])
    parser.add_argument("--pressures", type=float, nargs="+", default=[1e6, 2e6, 3e6])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--results", default="runs/bench/triaxial_rolling.jsonl")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args(argv)
    tasks = [
        Task(f"mu_r={m:g},p={args.pressures},seed={args.seed}",
             {"rolling_friction": m, "pressures_pa": args.pressures, "seed": args.seed})
        for m in args.rolling
    ]  # fmt: skip
    Path(args.results).parent.mkdir(parents=True, exist_ok=True)
    records = run_sweep(
        point, tasks, args.results, workers=args.workers, threads_per_task=1,
        description="triaxial mu_r",
    )  # fmt: skip
    rows = []
    print(f"{'mu_r':>6} {'mu_f':>7} {'phi (deg)':>10} {'E_ym (GPa)':>11} {'wall (s)':>9}")
    for record in records:
        r = record["result"]
        if r is None:
            print(f"{record['key']}: failed: {record.get('error')}")
            continue
        mu_r = r["settings"]["rolling_friction"]
        phi = (r.get("mohr_coulomb") or {}).get("friction_angle_deg")
        row = {
            "rolling_friction": mu_r,
            "friction_coefficient": r["mean"]["friction_coefficient"],
            "mohr_coulomb_friction_angle_deg": phi,
            "youngs_modulus_pa": r["mean"]["youngs_modulus_pa"],
            "wall_time_s": r["wall_time_s"],
        }
        rows.append(row)
        phi_text = f"{phi:10.1f}" if phi is not None else f"{'-':>10}"
        print(
            f"{mu_r:6.2f} {row['friction_coefficient']:7.3f} {phi_text} "
            f"{row['youngs_modulus_pa'] / 1e9:11.3f} {row['wall_time_s']:9.0f}"
        )
    print(json.dumps({"rangal_friction_coefficient": 0.87, "points": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
