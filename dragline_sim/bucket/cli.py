"""``dragline bucket``: bucket-fill runs, the thesis's experiments, bucket comparison and the
Newlands validation (scenarios are TOML files in SI units; see scenarios/bucket/)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from dragline_sim.errors import DraglineSimError

DEFAULT_SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "bucket" / "newlands.toml"


def _sweep_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--threads", type=int, help="Numba threads per run (default: all cores for one worker)"
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="local worker processes (default 1)",
    )
    parser.add_argument(
        "--scheduler",
        help="a Dask scheduler address (tcp://host:port) to "
        "run on a distributed cluster instead of local processes",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dragline bucket",
        description="Dragline bucket-fill model on the DEM engine (thesis 3.3). A run writes "
        "timeseries.csv, plots, VTK frames (ParaView: particles.pvd, bucket.pvd), "
        "checkpoint.npz and summary.json/md into OUT/<run name>; running it again resumes.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run (or resume) one scenario")
    run.add_argument(
        "scenario",
        nargs="?",
        default=str(DEFAULT_SCENARIO),
        help="scenario TOML (default: scenarios/bucket/newlands.toml)",
    )
    run.add_argument("--out", default="runs/bucket", help="parent of run folders")
    run.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint")
    run.add_argument("--threads", type=int, help="override run.threads")
    run.add_argument("--no-progress", action="store_true")
    check = sub.add_parser("check", help="validate a scenario without running it")
    check.add_argument("scenario")
    validate = sub.add_parser(
        "validate", help="the Newlands validation (Table 3.6): runs, score, report"
    )
    validate.add_argument("--scenario", default=str(DEFAULT_SCENARIO))
    validate.add_argument("--out", default="runs/newlands", help="run folders (resumable)")
    validate.add_argument(
        "--report",
        default="docs/reports/newlands",
        help="report folder (report.md, figures.json, plots)",
    )
    validate.add_argument(
        "--seeds", type=int, default=1, help="seeds per density (default 1: the thesis's six runs)"
    )
    _sweep_options(validate)
    experiment = sub.add_parser(
        "experiment",
        help="a thesis experiment (fragmentation, density, zones): runs and a report of which "
        "findings this model reproduces",
    )
    experiment.add_argument("file", help="experiment TOML, e.g. scenarios/bucket/density.toml")
    experiment.add_argument("--out", help="run folders (default runs/<file stem>)")
    experiment.add_argument("--report", help="report folder (default docs/reports/<file stem>)")
    _sweep_options(experiment)
    compare = sub.add_parser(
        "compare",
        help="two buckets on the same formation over several seeds: payload, distance to 90 "
        "%% payload, drag energy per tonne, with confidence intervals and paired t-tests",
    )
    compare.add_argument("scenario_a", help="scenario of bucket A (its bin sizes the beds)")
    compare.add_argument("scenario_b", help="scenario of bucket B (same formation and drag)")
    compare.add_argument("--seeds", type=int, default=3, help="number of seeds (default 3)")
    compare.add_argument("--labels", nargs=2, default=["A", "B"], metavar=("A", "B"))
    compare.add_argument("--out", default="runs/compare", help="run folders (resumable)")
    compare.add_argument("--report", help="report folder (default: --out)")
    _sweep_options(compare)
    stl = sub.add_parser("write-stl", help="write a scenario's bucket as STL (bucket frame)")
    stl.add_argument("out", help="STL file to write")
    stl.add_argument("--scenario", default=str(DEFAULT_SCENARIO))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from dragline_sim.bucket.scenario import load_scenario

    try:
        if args.command == "check":
            scenario = load_scenario(args.scenario)
            print(f"{args.scenario}: ok")
            return 0
        if args.command == "write-stl":
            from dragline_sim.bucket.shapes import bucket_shape

            shape = bucket_shape(load_scenario(args.scenario))
            print(shape.write_stl(args.out))
            return 0
        if args.command == "run":
            from dragline_sim.bucket.run import run_bucket_fill

            scenario = load_scenario(args.scenario)
            if args.threads:
                scenario = scenario.with_changes(run={"threads": args.threads})
            summary = run_bucket_fill(
                scenario, args.out, progress=not args.no_progress, fresh=args.fresh
            )
            print(json.dumps(summary, indent=2))
            return 0
        if args.command == "experiment":
            from dragline_sim.bucket.experiments import load_experiment, run_experiment

            spec, base = load_experiment(args.file)
            figures = run_experiment(
                spec,
                base,
                args.out or f"runs/{Path(args.file).stem}",
                args.report or f"docs/reports/{Path(args.file).stem}",
                workers=args.workers,
                threads_per_task=args.threads,
                scheduler=args.scheduler,
                progress=not args.no_progress,
            )
            for finding in figures["findings"]:
                mark = "reproduced" if finding["reproduced"] else "NOT reproduced"
                print(f"[{finding['section']}] {mark}: {finding['thesis']}")
            return 0
        if args.command == "compare":
            from dragline_sim.bucket.compare import compare_buckets

            figures = compare_buckets(
                load_scenario(args.scenario_a),
                load_scenario(args.scenario_b),
                args.out,
                args.report,
                seeds=range(args.seeds),
                labels=tuple(args.labels),
                workers=args.workers,
                threads_per_task=args.threads,
                scheduler=args.scheduler,
                progress=not args.no_progress,
            )
            print(json.dumps(figures["metrics"], indent=2))
            return 0
        if args.command == "validate":
            from dragline_sim.bucket.validation import validate

            figures = validate(
                load_scenario(args.scenario),
                args.out,
                args.report,
                seeds_per_density=args.seeds,
                workers=args.workers,
                threads_per_task=args.threads,
                scheduler=args.scheduler,
                progress=not args.no_progress,
            )
            print(json.dumps({k: v for k, v in figures.items() if k != "runs"}, indent=2))
            return 0
    except DraglineSimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
