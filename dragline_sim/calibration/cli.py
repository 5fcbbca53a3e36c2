"""``dragline calibrate``: the XGBoost calibration model of thesis 3.2 (DEM micro-parameters
from a formation's measured properties).

    dragline calibrate appendix-b            # the thesis's Appendix B, cross-validated
    dragline calibrate train DATASET.csv     # train and save a model from triaxial results
                                             # (--appendix-b: the Appendix B re-fit beside it)
    dragline calibrate generate --stage 1 --points 170   # virtual triaxial tests (resumable)
    dragline calibrate dataset                           # their training CSV
    dragline calibrate predict MODEL --youngs-modulus 2.8e8 --resilient-modulus 2.35e8 \\
        --poisson-ratio 0.36 --friction-coefficient 0.87
    dragline calibrate formation MODEL --refinements 3   # Rangal round trip (Table 3.4),
                                                         # refined by secant steps
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

from dragline_sim.errors import ConfigError, DraglineSimError
from dragline_sim.files import write_json, write_text

# the committed triaxial results: generation appends here, across sessions (issue 5's dataset)
COMMITTED_RESULTS = Path(__file__).resolve().parent / "data" / "triaxial_results.jsonl"


def _search_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--combinations",
        type=int,
        default=200,
        help="random-search draws of the Table 3.1 hyper-parameters (thesis 200)",
    )
    parser.add_argument("--cv-folds", type=int, default=10, help="folds scoring each draw")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="processes that score a draw's folds side by side (one per core)",
    )


def _flag(name: str) -> str:
    """The CLI flag of a property or option name: ``youngs_modulus`` -> ``--youngs-modulus``."""
    return "--" + name.replace("_", "-")


def _check_properties(properties: dict) -> None:
    """Refuse physically impossible measured properties before any model is read."""
    from dragline_sim.calibration.calibrator import check_properties

    check_properties(properties, spell=_flag)


def _at_least(args, low: int, *names: str) -> None:
    for name in names:
        value = getattr(args, name)
        if value is not None and value < low:
            raise ConfigError(f"{_flag(name)} must be {low} or more, got {value}")


def _settings(args):
    from dragline_sim.calibration.models import SearchSettings

    _at_least(args, 1, "combinations", "jobs")
    _at_least(args, 2, "cv_folds")

    return replace(
        SearchSettings(),
        n_iter=args.combinations,
        cv_folds=args.cv_folds,
        seed=args.seed,
        search_jobs=args.jobs,
    )


def _provenance_beside(csv_path: Path, rows: int) -> dict | None:
    """The provenance `dataset` wrote beside a CSV (same name, .json), if it describes it."""
    path = csv_path.with_suffix(".json")
    if not path.is_file():
        return None
    try:
        provenance = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        print(f"warning: {path} is not readable JSON ({err}); provenance not recorded",
              file=sys.stderr)  # fmt: skip
        return None
    if not isinstance(provenance, dict) or provenance.get("tests") != rows:
        print(f"warning: {path} does not describe {csv_path} ({rows} rows); provenance not "
              "recorded", file=sys.stderr)  # fmt: skip
        return None
    return provenance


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
    train.add_argument(
        "dataset",
        help="CSV of triaxial results (see calibration/dataset.py); the provenance `dataset` "
        "wrote beside it (same name, .json) is recorded with the model and in the report",
    )
    train.add_argument("--model", default="runs/calibration/model", help="model folder")
    train.add_argument("--report", default="docs/reports/calibration", help="report folder")
    train.add_argument(
        "--appendix-b",
        action="store_true",
        help="also re-fit Appendix B (one 80/20 split) into the same report (~5 min more)",
    )
    train.add_argument(
        "--checkpoint",
        help="folder of the resumable search records: a killed `train` run again with the "
        "same data and settings goes on from its last scored draw (default: MODEL/search)",
    )
    train.add_argument("--no-progress", action="store_true")
    _search_options(train)
    generate = sub.add_parser(
        "generate", help="run (or resume) a stage of virtual triaxial tests (thesis 3.2.3)"
    )
    generate.add_argument(
        "--stage",
        type=int,
        default=1,
        help="1: the wide cube; 2+: later stages, planned from the points of the earlier ones",
    )
    generate.add_argument(
        "--design",
        choices=("targeted", "box"),
        default="targeted",
        help="stages 2+: points aimed at earth-material properties through a surrogate of "
        "the earlier stages (default; plan saved beside --results), or a Latin hypercube "
        "in the box of the earlier earth-like points (the thesis's way)",
    )
    generate.add_argument("--points", type=int, default=170, help="parameter points (3 tests each)")
    generate.add_argument(
        "--results",
        default=str(COMMITTED_RESULTS),
        help="JSON Lines, appended (default: the committed dataset's, "
        "dragline_sim/calibration/data/triaxial_results.jsonl)",
    )
    generate.add_argument("--workers", type=int, default=1, help="local worker processes")
    generate.add_argument("--threads", type=int, default=1, help="Numba threads per point")
    generate.add_argument("--scheduler", help="a Dask scheduler address instead of local workers")
    generate.add_argument("--particles", type=int, default=1000, help="spheres per specimen")
    generate.add_argument("--seed", type=int, default=0)
    generate.add_argument("--no-progress", action="store_true")
    table = sub.add_parser("dataset", help="the training CSV (one row per test) from results")
    table.add_argument(
        "--results", default=str(COMMITTED_RESULTS), help="JSON Lines of the sweep (committed)"
    )
    table.add_argument("--out", default="runs/calibration/dataset.csv")
    table.add_argument(
        "--earth-materials",
        action="store_true",
        help="only the tests with earth-material properties (E_ym and E_rm 0.01-10 GPa, nu "
        "0.1-0.5, mu_f 0.26-3.7), as the thesis pruned its stage-one results (3.2.3)",
    )
    predict = sub.add_parser("predict", help="micro-parameters for measured properties (SI)")
    predict.add_argument("model", help="model folder written by `train`")
    for name in ("youngs-modulus", "resilient-modulus", "poisson-ratio", "friction-coefficient"):
        predict.add_argument(
            f"--{name}",
            type=float,
            required=True,
            help="Pa for moduli; Poisson's ratio positive (thesis: -v_pr)",
        )
    formation = sub.add_parser(
        "formation",
        help="predict a formation's micro-parameters, run the triaxial test with them, score "
        "it as Table 3.4 and refine in the simulator (default: the Rangal formation)",
    )
    formation.add_argument("model", help="model folder written by `train`")
    for name, (value, unit) in _RANGAL.items():
        formation.add_argument(
            f"--{name}", type=float, default=value, help=f"{unit} (default Rangal, Table 3.3)"
        )
    formation.add_argument(
        "--refinements", type=int, default=3, help="triaxial points after the ML one (3)"
    )
    formation.add_argument(
        "--refine",
        choices=("secant", "model"),
        default="secant",
        help="secant: Broyden steps in the simulator from the dataset's nearest points "
        "(default); model: ask the model for corrected properties",
    )
    formation.add_argument(
        "--results",
        default=str(COMMITTED_RESULTS),
        help="triaxial results whose points start the secant's Jacobian (default: the "
        "committed dataset's)",
    )
    formation.add_argument("--particles", type=int, default=1000, help="spheres per specimen")
    formation.add_argument(
        "--setting",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a TriaxialSettings override, repeatable (e.g. max_axial_strain=0.05)",
    )
    formation.add_argument("--threads", type=int, default=None, help="Numba threads")
    formation.add_argument(
        "--out", default="runs/calibration/round_trip", help="folder for round_trip.json/.md"
    )
    formation.add_argument(
        "--checkpoint",
        help="results file of the round trip's triaxial points (default: OUT/triaxial_points"
        ".jsonl); a rerun reads the finished ones back instead of running them again",
    )
    formation.add_argument(
        "--figures",
        help="a report's figures.json to add rangal_error_pct_before/_after to (e.g. "
        "docs/reports/calibration/figures.json, written by `train`)",
    )
    return parser


# Table 3.3: the Rangal formation's measured properties (SI; Poisson's ratio positive)
_RANGAL = {
    "youngs-modulus": (0.280e9, "Pa"),
    "resilient-modulus": (0.235e9, "Pa"),
    "poisson-ratio": (0.36, "positive nu (thesis: -v_pr)"),
    "friction-coefficient": (0.87, "mu_f, eq. 3.26"),
}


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

            dataset = read_dataset_csv(args.dataset)
            training = train_calibration_model(
                dataset,
                _settings(args),
                checkpoint=args.checkpoint or Path(args.model) / "search",
                progress=not args.no_progress,
                provenance=_provenance_beside(Path(args.dataset), dataset.rows),
            )
            save_calibration_model(training.model, args.model)
            appendix = {}
            if args.appendix_b:
                from dragline_sim.calibration.appendix_b import (
                    evaluate_appendix_b,
                    read_appendix_b_csv,
                )

                table = read_appendix_b_csv()
                appendix = {
                    "appendix": evaluate_appendix_b(table, _settings(args)),
                    "appendix_table": table,
                }
            paths = write_calibration_report(args.report, training=training, **appendix)
            print(paths["markdown"].read_text())
            return 0
        if args.command == "generate":
            from dragline_sim.calibration import generate
            from dragline_sim.sweep import load_results, run_sweep

            _at_least(args, 1, "stage", "points", "workers", "threads")
            _check_particles(args.particles)
            earlier = [
                r for r in load_results(args.results)
                if generate.stage_of(r["key"]) < args.stage
            ] if args.stage > 1 else []  # fmt: skip
            if args.stage > 1 and args.design == "targeted":
                from dragline_sim.calibration import targeting

                path = targeting.plan_path(args.results, args.stage)
                plan, made = targeting.load_or_make_plan(
                    path, generate.point_samples(earlier), args.points, args.stage, args.seed
                )
                print(
                    f"stage {args.stage}: {args.points} points aimed at earth-material "
                    f"properties, plan {'written to' if made else 'read from'} {path} "
                    f"(surrogate of {plan['fitted_points']} earlier points, cross-validated "
                    f"RMSE {plan['cv_rmse']})"
                )
                tasks = generate.planned_tasks(plan, particle_count=args.particles)
            else:
                box = (
                    generate.Box(generate.STAGE_ONE)
                    if args.stage == 1
                    else generate.refined_box(earlier)
                )
                print(f"stage {args.stage}: {args.points} points in {box.ranges}")
                tasks = generate.stage_tasks(
                    args.stage, args.points, box, args.seed, particle_count=args.particles
                )
            Path(args.results).parent.mkdir(parents=True, exist_ok=True)
            records = run_sweep(
                generate.run_calibration_point, tasks, args.results, scheduler=args.scheduler,
                workers=args.workers, threads_per_task=args.threads,
                progress=not args.no_progress, description=f"stage {args.stage}",
            )  # fmt: skip
            done = sum(1 for r in records if r.get("result"))
            print(f"{done} of {len(tasks)} points finished; results in {args.results}")
            return 0 if done == len(tasks) else 1
        if args.command == "dataset":
            from dragline_sim.calibration import generate
            from dragline_sim.calibration.dataset import write_dataset_csv

            dataset, provenance = generate.dataset_from_results(
                args.results, earth_materials=args.earth_materials
            )
            out = write_dataset_csv(dataset, args.out)
            generate.write_provenance(Path(out).with_suffix(".json"), provenance)
            print(json.dumps(provenance | {"csv": str(out)}, indent=2))
            return 0
        if args.command == "predict":
            from dragline_sim.calibration.calibrator import load_calibration_model

            properties = {
                "youngs_modulus": args.youngs_modulus,
                "resilient_modulus": args.resilient_modulus,
                "poisson_ratio": args.poisson_ratio,
                "friction_coefficient": args.friction_coefficient,
            }
            _check_properties(properties)
            model = load_calibration_model(args.model)
            for reason in model.outside_training(properties):
                print(f"warning: {reason}", file=sys.stderr)
            print(json.dumps(model.predict(properties), indent=2))
            return 0
        if args.command == "formation":
            return _formation(args)
    except DraglineSimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 1


def _formation(args) -> int:
    import numba

    from dragline_sim.calibration.calibrator import load_calibration_model
    from dragline_sim.calibration.roundtrip import (
        best_step,
        round_trip,
        round_trip_markdown,
        triaxial_properties,
    )
    from dragline_sim.sweep import load_results

    target = {
        "youngs_modulus": args.youngs_modulus,
        "resilient_modulus": args.resilient_modulus,
        "poisson_ratio": args.poisson_ratio,
        "friction_coefficient": args.friction_coefficient,
    }
    _check_properties(target)
    _at_least(args, 0, "refinements")
    _at_least(args, 1, "threads")
    settings = _triaxial_settings(args)
    if args.threads:
        numba.set_num_threads(args.threads)
    model = load_calibration_model(args.model)
    outside = model.outside_training(target)
    for reason in outside:
        print(f"warning: {reason}", file=sys.stderr)

    def report(index, step):
        errors = ", ".join(f"{k} {v:+.2f} %" for k, v in step.errors_pct.items())
        print(f"step {index}: {dict(step.parameters)} -> {errors}", flush=True)

    samples = None
    if args.refine == "secant" and args.refinements:
        from dragline_sim.calibration.generate import point_samples

        samples = point_samples(load_results(args.results))
    out = Path(args.out)
    checkpoint = Path(args.checkpoint) if args.checkpoint else out / "triaxial_points.jsonl"
    finished = len(load_results(checkpoint))  # none if the file is missing
    if finished:
        print(
            f"{finished} finished triaxial points in {checkpoint}: those this round trip "
            "asks for again are read back, not rerun"
        )
    steps = round_trip(
        target,
        model.predict,
        triaxial_properties(checkpoint=checkpoint, **settings),
        refinements=args.refinements,
        progress=report,
        method=args.refine,
        samples=samples,
    )
    out.mkdir(parents=True, exist_ok=True)
    record = {
        "model": str(args.model),
        "target": target,
        "steps": [s.as_dict() for s in steps],
        "best_step": steps.index(best_step(steps)),
        "refine": args.refine,
        "results": args.results if samples is not None else None,
        "triaxial_settings": settings,
        "checkpoint": str(checkpoint),
        "outside_training": outside,
    }
    write_json(out / "round_trip.json", record)
    write_text(out / "round_trip.md", round_trip_markdown(target, steps, args.refine, outside))
    if args.figures:
        figures_path = Path(args.figures)
        figures = json.loads(figures_path.read_text()) if figures_path.exists() else {}
        figures["rangal_error_pct_before"] = dict(steps[0].errors_pct)
        figures["rangal_error_pct_after"] = dict(best_step(steps).errors_pct)
        figures["rangal_round_trip"] = record
        write_json(figures_path, figures)
    print((out / "round_trip.md").read_text())
    return 0


def _check_particles(count: int) -> None:
    """``--particles``: the specimen size TriaxialSettings accepts, refused before any work."""
    from dragline_sim.triaxial.settings import TriaxialSettings

    try:
        TriaxialSettings(particle_count=count)
    except ConfigError as err:
        raise ConfigError(f"--particles: {err}") from err


def _triaxial_settings(args) -> dict:
    """``--particles`` and the ``--setting NAME=VALUE`` overrides, checked as TriaxialSettings
    checks them before the model is read or any test is run."""
    from dragline_sim.triaxial.settings import TriaxialSettings

    _check_particles(args.particles)
    settings = {"particle_count": args.particles}
    for item in args.setting:
        name, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--setting takes NAME=VALUE, got {item!r}")
        try:
            settings[name.strip()] = json.loads(value)
        except json.JSONDecodeError:
            settings[name.strip()] = value
    try:
        TriaxialSettings.from_mapping(settings)
    except (ConfigError, TypeError) as err:
        raise ConfigError(f"--setting: {err}") from err
    return settings


if __name__ == "__main__":
    raise SystemExit(main())
