"""What a cheaper triaxial protocol changes: a faster strain rate and an earlier post-peak stop.

A calibration point (three tests) costs minutes on one core, almost all of it axial loading:
the strain rate is set by the inertial number I (``inertial_number``) and a test runs until
the deviator is ``post_peak_drop`` below its peak *and* ``post_peak_strain`` beyond it. This
script runs the same micro-parameter points and seeds under a "base" protocol (by default the
lab's earlier one: I = 2.5e-4, a stop 0.02 past the peak) and a "fast" one (by default the
lab's present defaults, which this script's figures chose: I = 5e-4, still two times below the
quasi-static limit 1e-3, and a stop 0.01 past the peak) and prints, per property (E_ym, nu,
mu_f, means over the three pressures):

- the change fast - base on the same point and seed (rate and stop together),
- the seed-to-seed scatter under the base protocol (seed 0 against seed 1), the yardstick,
- the stop alone: the base curves cut where the fast stop rule would have ended them and read
  again (a change there means the rule would have stopped before the true peak),
- the cost ratio fast / base in steps (machine-independent) and in wall time.

Resumable: finished runs are kept in ``--results`` and skipped.

    .venv/bin/python bench/triaxial_protocol.py --workers 2

2026-12-17, this 2-core VM, 2 workers (figures in the README's triaxial section): E_ym -3.1 %,
nu +1.1 %, mu_f +0.1 % (mean changes) against a seed scatter of 2.1, 4.6 and 3.6 %; the stop
alone changed nothing (it kept 91 % of the records); 0.52 of the steps, 0.48 of the wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from dragline_sim.sweep import Task, run_sweep
from dragline_sim.triaxial.experiment import run_triaxial_point
from dragline_sim.triaxial.loading import PeakWatch
from dragline_sim.triaxial.properties import triaxial_properties
from dragline_sim.triaxial.settings import TriaxialSettings

PROPERTIES = ("youngs_modulus_pa", "poisson_ratio", "friction_coefficient")
# micro-parameter points inside the stage-two range (earth materials): E* (Pa), mu, k*, mu_r
POINTS = {
    "soft": {"effective_modulus_pa": 0.5e9, "friction": 1.0, "stiffness_ratio": 2.5,
             "rolling_friction": 0.5},
    "stiff": {"effective_modulus_pa": 2.0e9, "friction": 0.5, "stiffness_ratio": 1.5,
              "rolling_friction": 0.2},
}  # fmt: skip


def point(
    effective_modulus_pa: float,
    friction: float,
    stiffness_ratio: float,
    rolling_friction: float,
    seed: int,
    inertial_number: float,
    post_peak_strain: float,
) -> dict:
    return run_triaxial_point(
        effective_modulus_pa, friction, stiffness_ratio, seed=seed, include_curves=True,
        rolling_friction=rolling_friction, inertial_number=inertial_number,
        post_peak_strain=post_peak_strain,
    )  # fmt: skip


def cut_and_reread(test: dict, settings: TriaxialSettings) -> tuple[dict, float]:
    """A test's curves cut where ``settings``' stop rule ends them, read again; and the fraction
    of its records that cut keeps."""
    curves = test["curves"]
    strain = np.asarray(curves["axial_strain"])
    deviator = np.asarray(curves["deviatoric_stress_pa"])
    record_strain = (strain[-1] - strain[0]) / (len(strain) - 1)
    window = max(1, round(settings.smoothing_strain / record_strain))
    watch = PeakWatch(window, settings)
    stop = len(strain)
    for i, (e, q) in enumerate(zip(strain, deviator, strict=True)):
        if i > 0 and watch.finished(float(e), float(q)):
            stop = i + 1
            break
    props = triaxial_properties(
        strain[:stop],
        np.asarray(curves["radial_strain"])[:stop],
        np.asarray(curves["axial_stress_pa"])[:stop],
        test["pressure_pa"],
        modulus_range=settings.modulus_range,
        resilient_fraction=settings.resilient_fraction,
        smoothing_window=window,
    )
    return {name: getattr(props, name) for name in PROPERTIES}, stop / len(strain)


def relative(a: float, b: float) -> float:
    return (a - b) / abs(b)


def main(argv: list[str] | None = None) -> int:
    lab = TriaxialSettings()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--base-inertial-number", type=float, default=2.5e-4)
    parser.add_argument("--base-post-peak-strain", type=float, default=0.02)
    parser.add_argument("--fast-inertial-number", type=float, default=lab.inertial_number)
    parser.add_argument("--fast-post-peak-strain", type=float, default=lab.post_peak_strain)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--points", nargs="+", default=list(POINTS), choices=list(POINTS))
    parser.add_argument("--results", default="runs/bench/triaxial_protocol.jsonl")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args(argv)
    base = dataclasses.replace(
        lab, inertial_number=args.base_inertial_number,
        post_peak_strain=args.base_post_peak_strain,
    )  # fmt: skip
    protocols = {
        "base": (base.inertial_number, base.post_peak_strain),
        "fast": (args.fast_inertial_number, args.fast_post_peak_strain),
    }
    tasks = [
        Task(
            f"{name},seed={seed},I={rate:g},post={post:g}",
            {**POINTS[name], "seed": seed, "inertial_number": rate, "post_peak_strain": post},
        )
        for name in args.points
        for seed in args.seeds
        for rate, post in protocols.values()
    ]
    Path(args.results).parent.mkdir(parents=True, exist_ok=True)
    records = run_sweep(
        point, tasks, args.results, workers=args.workers, threads_per_task=1,
        description="triaxial protocol",
    )  # fmt: skip
    by_key = {r["key"]: r["result"] for r in records}
    failed = [r["key"] for r in records if r["result"] is None]
    if failed:
        print(f"failed runs: {failed}")

    def run(name, seed, protocol):
        rate, post = protocols[protocol]
        return by_key.get(f"{name},seed={seed},I={rate:g},post={post:g}")

    fast_settings = dataclasses.replace(base, post_peak_strain=args.fast_post_peak_strain)
    changes = {p: [] for p in PROPERTIES}  # fast vs base, same point and seed
    scatter = {p: [] for p in PROPERTIES}  # seed vs the first seed, base protocol
    cut = {p: [] for p in PROPERTIES}  # base curves cut by the fast stop rule
    kept, steps, walls = [], {"base": 0, "fast": 0}, {"base": 0.0, "fast": 0.0}
    print(f"{'point':>6} {'seed':>4} {'protocol':>8} {'E_ym GPa':>9} {'nu':>6} {'mu_f':>6} "
          f"{'steps':>8} {'wall s':>7}")  # fmt: skip
    for name in args.points:
        for seed in args.seeds:
            pair = {protocol: run(name, seed, protocol) for protocol in protocols}
            if any(r is None for r in pair.values()):
                continue
            for protocol, r in pair.items():
                n = sum(t["loading_steps"] + t["consolidation_steps"] for t in r["tests"])
                steps[protocol] += n
                walls[protocol] += r["wall_time_s"]
                m = r["mean"]
                print(f"{name:>6} {seed:4d} {protocol:>8} {m['youngs_modulus_pa'] / 1e9:9.3f} "
                      f"{m['poisson_ratio']:6.3f} {m['friction_coefficient']:6.3f} {n:8d} "
                      f"{r['wall_time_s']:7.0f}")  # fmt: skip
            for p in PROPERTIES:
                changes[p].append(relative(pair["fast"]["mean"][p], pair["base"]["mean"][p]))
            first = run(name, args.seeds[0], "base")
            if seed != args.seeds[0] and first is not None:
                for p in PROPERTIES:
                    scatter[p].append(relative(pair["base"]["mean"][p], first["mean"][p]))
            for test in pair["base"]["tests"]:
                reread, fraction = cut_and_reread(test, fast_settings)
                kept.append(fraction)
                for p in PROPERTIES:
                    cut[p].append(relative(reread[p], test[p]))

    def mean_abs(values):
        return float(np.mean(np.abs(values))) if values else float("nan")

    summary = {
        "fast": {"inertial_number": protocols["fast"][0], "post_peak_strain": protocols["fast"][1]},
        "base": {"inertial_number": protocols["base"][0], "post_peak_strain": protocols["base"][1]},
        "change_fast_vs_base_mean_abs": {p: mean_abs(v) for p, v in changes.items()},
        "change_fast_vs_base_mean": {p: float(np.mean(v)) if v else None
                                     for p, v in changes.items()},
        "seed_scatter_mean_abs": {p: mean_abs(v) for p, v in scatter.items()},
        "stop_rule_alone_max_abs": {p: float(np.max(np.abs(v))) if v else None
                                    for p, v in cut.items()},
        "stop_rule_records_kept_mean": float(np.mean(kept)) if kept else None,
        "step_ratio_fast_vs_base": steps["fast"] / steps["base"] if steps["base"] else None,
        "wall_ratio_fast_vs_base": walls["fast"] / walls["base"] if walls["base"] else None,
    }  # fmt: skip
    print()
    print(f"{'property':>22} {'fast-base (mean |d|)':>21} {'(mean d)':>9} "
          f"{'seed scatter':>13} {'stop alone (max)':>17}")  # fmt: skip
    def value(v):
        return float("nan") if v is None else v

    for p in PROPERTIES:
        print(f"{p:>22} {summary['change_fast_vs_base_mean_abs'][p]:21.1%} "
              f"{value(summary['change_fast_vs_base_mean'][p]):9.1%} "
              f"{summary['seed_scatter_mean_abs'][p]:13.1%} "
              f"{value(summary['stop_rule_alone_max_abs'][p]):17.2%}")  # fmt: skip
    print(f"records the fast stop rule keeps of the base curves: "
          f"{value(summary['stop_rule_records_kept_mean']):.0%} (mean)")
    print(f"cost fast / base: {summary['step_ratio_fast_vs_base']:.2f} in steps, "
          f"{summary['wall_ratio_fast_vs_base']:.2f} in wall time")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
