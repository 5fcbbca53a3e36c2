"""``dragline sim``: run DEM scenarios from TOML files."""

from __future__ import annotations

import argparse
import json
import sys

from dragline_sim.errors import DraglineSimError


def _at_least(low: int):
    """An argparse type: an integer >= ``low`` (argparse then names the option in its error)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {value}")
        return value

    return parse


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dragline sim",
        description="DEM simulation: run or check a TOML scenario (SI units). A run writes "
        "timeseries.csv, VTK frames (ParaView: open particles.pvd), checkpoint.npz and "
        "summary.json into OUT/<name>; running it again resumes from the checkpoint.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run (or resume) a scenario")
    run.add_argument("scenario", help="scenario TOML file (see scenarios/README.md)")
    run.add_argument("--out", default="runs", help="parent folder of run folders (default: runs)")
    run.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint")
    run.add_argument("--steps", type=_at_least(0), help="override simulation.steps")
    run.add_argument("--threads", type=_at_least(1), help="override simulation.threads")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    check = sub.add_parser("check", help="validate a scenario without running it")
    check.add_argument("scenario")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from dataclasses import replace

    from dragline_sim.dem.scenario import load_scenario

    try:
        scenario = load_scenario(args.scenario)
        if args.command == "check":
            from dragline_sim.dem.scenario import boundaries

            planes, meshes = boundaries(scenario)  # loads and checks the mesh files too
            print(
                f"{args.scenario}: ok ({scenario.settings.steps} steps, {len(planes)} planes, "
                f"{len(meshes)} meshes)"
            )
            return 0
        overrides = {}
        if args.steps is not None:
            overrides["steps"] = args.steps
        if args.threads is not None:
            overrides["threads"] = args.threads
        if overrides:
            scenario = replace(scenario, settings=replace(scenario.settings, **overrides))
        from dragline_sim.dem.run import run_scenario

        summary = run_scenario(scenario, args.out, progress=not args.no_progress, fresh=args.fresh)
    except DraglineSimError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
