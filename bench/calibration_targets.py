"""Which scale XGBoost should learn each micro-parameter on: the value or its logarithm.

    .venv/bin/python bench/calibration_targets.py [RESULTS.jsonl] [--combinations 30]
        [--earth-only] [--targets ...] [--jobs 2]

The sweep samples E* and mu log-uniformly (generate.STAGE_ONE). This fits the calibration
model's XGBoost regressor for each target on the same grouped 80/20 split of the results'
tests (a point's three tests on one side): on the target; for E* and mu also on its
logarithm, once searched for the lowest RMSE of the value and once for the lowest RMSE of ln
(the calibrator's E*); and E* once more as the dimensionless E* / E_ym, multiplied back by the
test's E_ym (by dimensional analysis E_ym is E* times a function of the dimensionless
parameters); each tuned by the same random search (fewer draws and folds than the thesis's
200 x 10, to keep the run short), and prints per target and scale the held-out RMSE (GPa for
E*; the thesis's Table 5.1 metric), the median relative error |predicted / actual - 1| over
all held-out tests and over those with earth-material properties (generate.EARTH_MATERIAL,
where formations are calibrated), and the polynomial baseline's figures beside them. Ends
with one JSON line. ``--earth-only`` splits, fits and scores the earth-like tests alone, as
the thesis pruned its stage-one results to earth materials (3.2.3).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dragline_sim.calibration.calibrator import TARGET_MODEL_UNITS  # noqa: E402
from dragline_sim.calibration.dataset import TARGETS  # noqa: E402
from dragline_sim.calibration.features import dataset_features  # noqa: E402
from dragline_sim.calibration.generate import (  # noqa: E402
    EARTH_MATERIAL,
    STAGE_ONE,
    dataset_from_results,
)
from dragline_sim.calibration.models import (  # noqa: E402
    SearchSettings,
    duplicate_groups,
    fit_target,
    rmse,
    train_test_indices,
)

DEFAULT = ROOT / "dragline_sim" / "calibration" / "data" / "triaxial_results.jsonl"
_COLUMNS = {  # EARTH_MATERIAL's names -> the dataset's
    "youngs_modulus_pa": "youngs_modulus",
    "resilient_modulus_pa": "resilient_modulus",
    "poisson_ratio": "poisson_ratio",
    "friction_coefficient": "friction_coefficient",
}
# targets the sweep samples log-uniformly (STAGE_ONE's names carry units)
LOG_SAMPLED = tuple(
    t for t in TARGETS for n, r in STAGE_ONE.items() if n.startswith(t) and r[2] == "log"
)


def _median_relative(actual: np.ndarray, predicted: np.ndarray) -> float:
    return float(np.median(np.abs(predicted / actual - 1.0))) if len(actual) else float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", nargs="?", default=str(DEFAULT), help="the sweep's JSON Lines")
    parser.add_argument("--combinations", type=int, default=30, help="random-search draws")
    parser.add_argument("--cv-folds", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=1, help="processes scoring a draw's folds")
    parser.add_argument("--targets", nargs="+", choices=TARGETS, default=list(TARGETS))
    parser.add_argument(
        "--earth-only",
        action="store_true",
        help="split, fit and score only the tests with earth-material properties",
    )
    args = parser.parse_args(argv)
    dataset, provenance = dataset_from_results(args.results)
    earth_rows = np.ones(dataset.rows, dtype=bool)
    for name, (low, high) in EARTH_MATERIAL.items():
        values = dataset.column(_COLUMNS[name])
        earth_rows &= (values >= low) & (values <= high)
    kept = earth_rows if args.earth_only else np.ones(dataset.rows, dtype=bool)

    def column(name: str) -> np.ndarray:
        return dataset.column(name)[kept]

    x = dataset_features(dataset).values[kept]
    micro = np.column_stack([column(t) for t in TARGETS])
    groups = duplicate_groups(x, micro)
    train, test = train_test_indices(groups, 0.2, args.seed)
    earth = earth_rows[kept][test]
    settings = SearchSettings(
        n_iter=args.combinations, cv_folds=args.cv_folds, seed=args.seed, search_jobs=args.jobs
    )
    print(
        f"{provenance['tests']} tests of {provenance['points']} points, {int(kept.sum())} "
        f"used{' (earth-like only)' if args.earth_only else ''}; held out "
        f"{len(test)} tests ({int(earth.sum())} earth-like); search {args.combinations} x "
        f"{args.cv_folds}-fold"
    )
    print(f"{'target':18s} {'model':26s} {'RMSE':>10s} {'med rel':>8s} {'earth':>8s}")
    out: dict[str, dict] = {}
    for target in args.targets:
        unit, scale = TARGET_MODEL_UNITS[target]
        y = column(target) / scale
        if np.ptp(y[train]) == 0:
            continue
        fit = fit_target(x, y, train, test, settings, groups)  # XGBoost on y, and the baseline
        rows = {"xgboost on value": fit.xgboost_predicted}
        if target in LOG_SAMPLED:
            log = fit_target(x, y, train, test, settings, groups, log_target=True)
            rows["xgboost on ln"] = log.xgboost_predicted
            relative = fit_target(x, y, train, test, settings, groups, score_on_ln=True)
            rows["xgboost on ln, ln-scored"] = relative.xgboost_predicted
        if target == "effective_modulus":
            e_ym = column("youngs_modulus") / scale
            ratio = fit_target(x, y / e_ym, train, test, settings, groups)
            rows["xgboost on E*/E_ym"] = ratio.xgboost_predicted * e_ym[test]
        rows["polynomial (eq. 3.30)"] = fit.polynomial_predicted
        out[target] = {}
        for name, predicted in rows.items():
            figures = {
                "rmse": rmse(y[test], predicted),
                "median_relative_error": _median_relative(y[test], predicted),
                "median_relative_error_earth": _median_relative(y[test][earth], predicted[earth]),
            }
            out[target][name] = figures
            print(
                f"{target:18s} {name:26s} {figures['rmse']:10.4g} "
                f"{figures['median_relative_error']:8.3f} "
                f"{figures['median_relative_error_earth']:8.3f}   ({unit})"
            )
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
