"""Saved calibration models scored on the held-out tests, in absolute and relative terms.

    .venv/bin/python bench/calibration_relative_error.py DATASET.csv MODEL [MODEL ...]

``train`` reports each target's held-out RMSE on the value (Table 5.1's metric). A formation's
calibration is judged in percent (Table 3.4), and E* spans three decades, so this also prints
the RMSE of ln(predicted / actual) and the median |predicted / actual - 1|, over all held-out
tests and over the soft ones (E_ym below 1 GPa, where the Rangal formation's 0.28 GPa lies).
The held-out rows are those ``train`` held out (``calibrator.held_out_split`` with the default
split settings). Each MODEL is a folder written by ``train``, e.g. the committed
``docs/reports/calibration/model`` beside one of an earlier commit. Ends with one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
from math import nan
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dragline_sim.calibration.calibrator import (  # noqa: E402
    TARGET_MODEL_UNITS,
    held_out_split,
    load_calibration_model,
)
from dragline_sim.calibration.dataset import read_dataset_csv  # noqa: E402

PROPERTIES = ("youngs_modulus", "resilient_modulus", "poisson_ratio", "friction_coefficient")
SOFT_PA = 1e9


def _scores(actual: np.ndarray, predicted: np.ndarray) -> dict[str, float]:
    out = {"rmse": float(np.sqrt(np.mean((predicted - actual) ** 2)))}
    if np.all(actual > 0) and np.all(predicted > 0):
        out["rmse_ln"] = float(np.sqrt(np.mean(np.log(predicted / actual) ** 2)))
        out["median_relative"] = float(np.median(np.abs(predicted / actual - 1.0)))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", help="the dataset CSV `train` was given")
    parser.add_argument("models", nargs="+", help="model folders written by `train`")
    args = parser.parse_args(argv)
    dataset = read_dataset_csv(args.dataset)
    _, _, _, test = held_out_split(dataset)
    properties = {p: dataset.column(p)[test] for p in PROPERTIES}
    soft = properties["youngs_modulus"] < SOFT_PA
    print(f"{len(test)} held-out tests, {int(soft.sum())} with E_ym < {SOFT_PA / 1e9:g} GPa")
    out: dict[str, dict] = {}
    for folder in args.models:
        model = load_calibration_model(folder)
        predicted = model.predict(properties)
        out[folder] = {}
        for target in model.xgboost:
            actual = dataset.column(target)[test]
            unit, scale = TARGET_MODEL_UNITS[target]
            every = _scores(actual / scale, predicted[target] / scale)
            softer = _scores(actual[soft] / scale, predicted[target][soft] / scale)
            out[folder][target] = {"all": every, "soft": softer}
            unit = "" if unit == "1" else f" {unit}"
            cells = [
                f"{name}: RMSE {s['rmse']:.4g}{unit}, RMSE of ln {s.get('rmse_ln', nan):.3g}, "
                f"median |rel| {s.get('median_relative', nan):.3g}"
                for name, s in (("all", every), ("soft", softer))
            ]
            print(f"{folder} {target}: " + "; ".join(cells))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
