"""``dragline loop``: close the loop between a model and measured data.

dragline loop run data/measured/newlands_payloads      # report into docs/reports/loop/<name>
dragline loop models                                   # the models and their effects
dragline loop example-survey OUT --tilt-bias-deg 0.5   # a synthetic stereo survey dataset
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dragline_sim.errors import ConfigError, DraglineSimError
from dragline_sim.files import OutputNameError, check_output_name


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dragline loop",
        description="Fit a model to measured data, examine the residuals, try each candidate "
        "effect with cross-validation and keep one only when the stated decision rule "
        "supports it; write report.md, figures.json and plots (docs/loop.md).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run the loop on a dataset folder (dataset.toml + CSV)")
    run.add_argument("dataset", help="dataset folder or its dataset.toml")
    run.add_argument("--out", help="report folder (default docs/reports/loop/<dataset name>)")
    run.add_argument("--effects", help="comma-separated effects to try (default: all)")
    run.add_argument("--min-improvement", type=float, default=0.2,
                     help="fraction the held-out error must fall by (default 0.2)")  # fmt: skip
    run.add_argument("--min-aicc-drop", type=float, default=4.0, help="AICc drop (default 4)")
    run.add_argument("--alpha", type=float, default=0.05, help="family-wise level (default 0.05)")
    run.add_argument("--robust", action="store_true",
                     help="Huber loss (robust to gross outliers; the rows it rejects are listed)")
    sub.add_parser("models", help="list the models and their candidate effects")
    survey = sub.add_parser("example-survey", help="write a synthetic stereo survey dataset")
    survey.add_argument("out", help="dataset folder to write")
    survey.add_argument("--rows", type=int, default=200, help="objects surveyed (default 200)")
    survey.add_argument("--tilt-bias-deg", type=float, default=0.0,
                        help="hidden bias of both tilt sensors (deg)")  # fmt: skip
    survey.add_argument("--baseline-error-m", type=float, default=0.0,
                        help="hidden baseline error (m)")  # fmt: skip
    survey.add_argument("--seed", type=int, default=0)
    return parser


def _models() -> None:
    from dragline_sim.loop import models

    for name, cls in models.model_classes().items():
        print(f"{name}: {cls.description}")
    print("effects: run `dragline loop run` on a dataset of that model; see docs/loop.md")


EXAMPLES_GROUP = "dragline.loop_examples"
"""Entry points ``model name -> writer(out, name, *, rows, tilt_bias_deg, baseline_error_m,
seed) -> Path``; ``example-survey`` runs the ``stereo_ranging`` one."""


def _example_survey(args) -> Path:
    from importlib.metadata import entry_points

    writers = {ep.name: ep for ep in entry_points(group=EXAMPLES_GROUP)}
    if "stereo_ranging" not in writers:
        raise ConfigError(
            "example-survey needs the stereo_ranging example of the dragline_perception "
            f"package (entry point group {EXAMPLES_GROUP}); it is not installed"
        )
    write = writers["stereo_ranging"].load()
    name = _output_name(Path(args.out).resolve().name, "the dataset folder's name")
    return write(args.out, name, rows=args.rows, tilt_bias_deg=args.tilt_bias_deg,
                 baseline_error_m=args.baseline_error_m, seed=args.seed)  # fmt: skip


def _output_name(name: str, what: str) -> str:
    try:
        return check_output_name(name, what)
    except OutputNameError as err:
        raise ConfigError(str(err)) from err


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "models":
            _models()
            return 0
        if args.command == "example-survey":
            print(f"wrote {_example_survey(args)}")
            return 0
        from dragline_sim.loop.dataset import load_dataset
        from dragline_sim.loop.decide import DecisionRule, run_loop
        from dragline_sim.loop.models import model_for
        from dragline_sim.loop.report import write_report

        dataset = load_dataset(args.dataset)
        model = model_for(dataset)
        rule = DecisionRule(args.min_improvement, args.min_aicc_drop, args.alpha,
                            "huber" if args.robust else "squared")  # fmt: skip
        effects = args.effects.split(",") if args.effects else None
        result = run_loop(model, dataset, rule, effects, log=print)
        name = _output_name(dataset.name, f"{dataset.source}: [dataset] name")
        out = Path(args.out) if args.out else Path("docs/reports/loop") / name
        figures = write_report(out, result)
        if figures["error_before"] is None:  # too few rows to hold any out
            errors = f"in-sample {dataset.metric} {figures['error_before_in_sample']:.4g}"
        else:
            errors = (f"held-out {dataset.metric} {figures['error_before']:.4g} -> "
                      f"{figures['error_after']:.4g}")  # fmt: skip
        print(f"{dataset.name}: {figures['chosen_effect']}; {errors}; report {out}/report.md")
        return 0
    except DraglineSimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
