"""The loop's verdicts on stereo surveys made from 3-D geometry, with the effect put in.

Prints, per survey, what was put into the geometry, the verdict, the chosen effects and their
fitted size against the truth, the held-out error before and after, the unexplained structure
left and the wall time. The surveys are those of test/sim/loop/test_loop_verdicts.py
(``survey_geometry.geometric_survey``: independent of ``rig_errors.py``), with more seeds.

    .venv/bin/python bench/loop_verdicts.py            # the figures of docs/loop.md
    .venv/bin/python bench/loop_verdicts.py --seeds 3
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test" / "sim" / "loop"))

from survey_geometry import geometric_survey  # noqa: E402

from dragline_sim.loop.decide import DecisionRule, run_loop  # noqa: E402
from dragline_sim.loop.models import model_for  # noqa: E402

CASES = {
    "control": ({}, False),
    "control, 5 % outliers": ({"outlier_fraction": 0.05}, False),
    "tilt bias 0.2 deg": ({"tilt_bias_rad": math.radians(0.2)}, False),
    "baseline +0.3 m": ({"baseline_error_m": 0.3}, False),
    "tilt gain +0.4 %": ({"tilt_scale_error": 0.004}, False),
    "right principal point +12 px": ({"right_cx_offset_px": 12.0}, False),
    "right exposure 60 ms late": ({"right_exposure_delay_s": 0.06}, False),
    "tilt bias 0.2 deg + baseline +0.3 m": (
        {"tilt_bias_rad": math.radians(0.2), "baseline_error_m": 0.3}, False
    ),
    "tilt bias drifting 0 -> 0.3 deg": (
        {"tilt_bias_drift_rad_per_s": math.radians(0.3) / 600.0}, False
    ),
    "tilt bias 0.3 deg, 5 % outliers, least squares": (
        {"tilt_bias_rad": math.radians(0.3), "outlier_fraction": 0.05}, False
    ),
    "tilt bias 0.3 deg, 5 % outliers, Huber": (
        {"tilt_bias_rad": math.radians(0.3), "outlier_fraction": 0.05}, True
    ),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=3, help="surveys per case (default 3)")
    parser.add_argument("--rows", type=int, default=200, help="objects per survey (default 200)")
    args = parser.parse_args(argv)
    print("| survey | seed | verdict | chosen (fitted / true) | held-out RMSE before -> after "
          "(m) | unexplained | outliers found / put in | s |")
    print("|---|---|---|---|---|---|---|---|")
    for label, (errors, robust) in CASES.items():
        for seed in range(args.seeds):
            data, truth, outliers = geometric_survey(seed=seed, rows=args.rows, **errors)
            rule = DecisionRule(loss="huber") if robust else DecisionRule()
            started = time.perf_counter()
            figures = run_loop(model_for(data), data, rule).figures()
            wall = time.perf_counter() - started
            sizes = ", ".join(
                f"{k} {v:.4g} / {truth[k]:.4g}" if truth.get(k) else f"{k} {v:.4g}"
                for k, v in figures["effect_parameters"].items()
            )
            left = "; ".join(f"{u['statistic']} vs {u['variable']} (Holm p {u['p_holm']:.1g})"
                             for u in figures["unexplained_structure"]) or "-"  # fmt: skip
            print(
                f"| {label} | {seed} | {figures['chosen_effect']} | {sizes or '-'} | "
                f"{figures['error_before']:.3g} -> {figures['error_after']:.3g} | {left} | "
                f"{len(figures['outliers'])} / {len(outliers)} | {wall:.0f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
