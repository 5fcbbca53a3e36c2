"""``dragline calibrate``: the XGBoost calibration model of thesis 3.2 (DEM micro-parameters
from a formation's measured properties).

    dragline calibrate appendix-b            # the thesis's Appendix B, cross-validated
    dragline calibrate train DATASET.csv     # train and save a model from triaxial results
    dragline calibrate predict MODEL --youngs-modulus 2.8e8 --resilient-modulus 2.35e8 \\
        --poisson-ratio 0.36 --friction-coefficient 0.87
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace

from dragline_sim.errors import DraglineSimError


def _search_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--combinations",
        type=int,
        default=200,
        help="random-search draws of the Table 3.1 hyper-parameters (thesis 200)",
    )
    parser.add_argument("--cv-folds", type=int, default=10, help="folds scoring each draw")
    parser.add_argument("--seed", type=int, default=0)


def _settings(args):
    from dragline_sim.calibration.models import SearchSettings

    return replace(
        SearchSettings(), n_iter=args.combinations, cv_folds=args.cv_folds, seed=args.seed
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dragline calibrate", description=__doc__.split("\n\n")[0]
    )
    sub = parser.add_subparsers(dest="command", required=True)
    appendix = sub.add_parser(
        "appendix-b",
        help="train and score the pipeline on Appendix B "
        "and print the table beside the thesis's Table 5.1",
    )
    appendix.add_argument(
        "--outer-folds",
        type=int,
        default=None,
        help="score by k-fold cross-validation (default: one 80/20 split)",
    )
    appendix.add_argument(
        "--report",
        default="docs/reports/calibration_appendix_b",
        help="folder for figures.json, calibration.md and plots",
    )
    _search_options(appendix)
    train = sub.add_parser("train", help="train, score and save a model from a dataset CSV")
    train.add_argument("dataset", help="CSV of triaxial results (see calibration/dataset.py)")
    train.add_argument("--model", default="runs/calibration/model", help="model folder")
    train.add_argument("--report", default="docs/reports/calibration", help="report folder")
    _search_options(train)
    predict = sub.add_parser("predict", help="micro-parameters for measured properties (SI)")
    predict.add_argument("model", help="model folder written by `train`")
    for name in ("youngs-modulus", "resilient-modulus", "poisson-ratio", "friction-coefficient"):
        predict.add_argument(
            f"--{name}",
            type=float,
            required=True,
            help="Pa for moduli; Poisson's ratio positive (thesis: -v_pr)",
        )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "appendix-b":
            from dragline_sim.calibration.appendix_b import evaluate_appendix_b, read_appendix_b_csv
            from dragline_sim.calibration.report import write_calibration_report

            table = read_appendix_b_csv()
            evaluation = evaluate_appendix_b(table, _settings(args), args.outer_folds)
            paths = write_calibration_report(args.report, appendix=evaluation, appendix_table=table)
            print(paths["markdown"].read_text())
            return 0
        if args.command == "train":
            from dragline_sim.calibration.calibrator import (
                save_calibration_model,
                train_calibration_model,
            )
            from dragline_sim.calibration.dataset import read_dataset_csv
            from dragline_sim.calibration.report import write_calibration_report

            training = train_calibration_model(read_dataset_csv(args.dataset), _settings(args))
            save_calibration_model(training.model, args.model)
            paths = write_calibration_report(args.report, training=training)
            print(paths["markdown"].read_text())
            return 0
        if args.command == "predict":
            from dragline_sim.calibration.calibrator import load_calibration_model

            model = load_calibration_model(args.model)
            prediction = model.predict(
                {
                    "youngs_modulus": args.youngs_modulus,
                    "resilient_modulus": args.resilient_modulus,
                    "poisson_ratio": args.poisson_ratio,
                    "friction_coefficient": args.friction_coefficient,
                }
            )
            print(json.dumps(prediction, indent=2))
            return 0
    except DraglineSimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
