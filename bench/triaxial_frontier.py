"""What a sphere specimen can reach at the Rangal formation's softness: mu_f against nu over k*.

The Rangal formation (Table 3.3) has E_ym = 0.28 GPa, Poisson's ratio 0.36 and mu_f = 0.87
together. In this lab a Poisson's ratio that high needs a large stiffness ratio k*, which
lowers E_ym and mu_f. This script runs specimens whose contacts neither slide nor roll (contact
friction mu = 100, rolling resistance mu_r = 2: the most friction the micro-parameters can
give) at one E* for each k*, at the thesis's pressures, and prints E_ym, nu and mu_f (means over
the pressures) per k*, then one JSON line. Where mu_f stays below 0.87 x 0.95 at nu near 0.36,
no (E*, mu, k*, mu_r) of this sphere model meets the Rangal formation within 5 % on both.
Resumable: finished points are kept in ``--results`` and skipped.

With the lab's earlier 5 % strain cap (``--max-axial-strain 0.05``) these specimens were still
hardening at the cap, so the frontier it printed (mu_f 0.81 at nu 0.35) was the cap's, not
the spheres': see ``max_axial_strain`` in :mod:`dragline_sim.triaxial.settings`.

    .venv/bin/python bench/triaxial_frontier.py                     # E* 1 GPa, k* 1, 2.5, 4, 6.5
    .venv/bin/python bench/triaxial_frontier.py --effective-modulus 0.85e9 --stiffness-ratio 6.5
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dragline_sim.sweep import Task, run_sweep
from dragline_sim.triaxial.experiment import run_triaxial_point
from dragline_sim.triaxial.settings import TriaxialSettings

RANGAL = {"youngs_modulus_pa": 0.280e9, "poisson_ratio": 0.36, "friction_coefficient": 0.87}


def point(
    effective_modulus_pa: float,
    stiffness_ratio: float,
    friction: float,
    rolling_friction: float,
    pressures_pa: list[float],
    seed: int,
    max_axial_strain: float,
) -> dict:
    return run_triaxial_point(
        effective_modulus_pa, friction, stiffness_ratio, pressures_pa, seed,
        rolling_friction=rolling_friction, max_axial_strain=max_axial_strain,
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--effective-modulus", type=float, default=1.0e9, help="E* (Pa)")
    parser.add_argument("--stiffness-ratio", type=float, nargs="+", default=[1.0, 2.5, 4.0, 6.5])
    parser.add_argument("--friction", type=float, default=100.0, help="contact mu")
    parser.add_argument("--rolling-friction", type=float, default=2.0, help="mu_r")
    parser.add_argument(
        "--max-axial-strain", type=float, default=TriaxialSettings().max_axial_strain,
        help="where a test still hardening stops (the lab's default, 0.15)",
    )  # fmt: skip
    parser.add_argument("--pressures", type=float, nargs="+", default=[1e6, 2e6, 3e6])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--results", default="runs/bench/triaxial_frontier.jsonl")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args(argv)
    tasks = [
        Task(
            f"E*={args.effective_modulus:g},k*={k:g},mu={args.friction:g},"
            f"mu_r={args.rolling_friction:g},p={args.pressures},seed={args.seed},"
            f"cap={args.max_axial_strain:g}",
            {"effective_modulus_pa": args.effective_modulus, "stiffness_ratio": k,
             "friction": args.friction, "rolling_friction": args.rolling_friction,
             "pressures_pa": args.pressures, "seed": args.seed,
             "max_axial_strain": args.max_axial_strain},
        )
        for k in args.stiffness_ratio
    ]  # fmt: skip
    Path(args.results).parent.mkdir(parents=True, exist_ok=True)
    records = run_sweep(
        point, tasks, args.results, workers=args.workers, threads_per_task=1,
        description="triaxial frontier",
    )  # fmt: skip
    rows = []
    print(f"{'k*':>5} {'E_ym (GPa)':>11} {'nu':>6} {'mu_f':>6} {'wall (s)':>9}  "
          "mu_f per pressure (strain at its peak; * = still hardening at the cap)")
    for record in records:
        r = record["result"]
        if r is None:
            print(f"{record['key']}: failed: {record.get('error')}")
            continue
        row = {
            "effective_modulus_pa": r["effective_modulus_pa"],
            "stiffness_ratio": r["stiffness_ratio"],
            "friction": r["friction"],
            "rolling_friction": r["settings"]["rolling_friction"],
            "youngs_modulus_pa": r["mean"]["youngs_modulus_pa"],
            "poisson_ratio": r["mean"]["poisson_ratio"],
            "friction_coefficient": r["mean"]["friction_coefficient"],
            "wall_time_s": r["wall_time_s"],
            "max_axial_strain": r["settings"]["max_axial_strain"],
            "friction_coefficient_by_pressure": [t["friction_coefficient"] for t in r["tests"]],
            "peak_axial_strain": [t["peak_axial_strain"] for t in r["tests"]],
            "peak_before_end": [t["peak_before_end"] for t in r["tests"]],
        }
        rows.append(row)
        print(
            f"{row['stiffness_ratio']:5.2f} {row['youngs_modulus_pa'] / 1e9:11.3f} "
            f"{row['poisson_ratio']:6.3f} {row['friction_coefficient']:6.3f} "
            f"{row['wall_time_s']:9.0f}  "
            + ", ".join(
                f"{m:.3f} ({e:.3f}{'' if peaked else '*'})"
                for m, e, peaked in zip(
                    row["friction_coefficient_by_pressure"], row["peak_axial_strain"],
                    row["peak_before_end"], strict=True,
                )
            )  # fmt: skip
        )
    print(json.dumps({"rangal": RANGAL, "points": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
