"""The one ``dragline`` command. Each subcommand is imported only when it is run.

A subcommand is a function ``main(argv: list[str]) -> int`` that parses its own arguments with
argparse (``prog="dragline <name>"``), so ``dragline <name> --help`` shows that subcommand's
help. Adding one is one line in :data:`SUBCOMMANDS`.

Importing this module imports neither ``rclpy`` nor ``torch``: ``dragline --help`` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence

__all__ = ["SUBCOMMANDS", "build_parser", "load_subcommand", "main"]

#: name -> (module path, function name, one-line help). Kept in the order ``--help`` lists them.
SUBCOMMANDS: dict[str, tuple[str, str, str]] = {
    "demo": ("dragline_perception.demo", "main", "run the main job on its embedded defaults"),
    "sim": ("dragline_sim.cli", "main", "DEM simulation: run a TOML scenario"),
    "bucket": (
        "dragline_sim.bucket.cli",
        "main",
        "bucket-fill model: runs, experiments, validation",
    ),
    "calibrate": (
        "dragline_sim.calibration.cli",
        "main",
        "XGBoost calibration of DEM parameters (thesis 3.2)",
    ),
    "loop": (
        "dragline_sim.loop.cli",
        "main",
        "measured data: residuals, missing effect, error",
    ),
    "synth": ("dragline_perception.data.synthetic", "main", "write synthetic labelled mine scenes"),
    "train": ("dragline_perception.training.cli", "main", "train or resume a DragNet model"),
    "sample-bag": ("dragline_perception.bags.sample", "main", "write a stereo sample bag"),
    "replay": ("dragline_perception.bags.replay", "main", "run a stereo bag through the pipeline"),
    "ranging-accuracy": ("dragline_perception.bags.accuracy", "main", "ranging accuracy on a bag"),
    "evaluate": ("dragline_perception.training.evaluate", "main", "score a DragNet model"),
    "play": ("dragline_perception.node.bag_player", "main", "publish a rosbag2 over DDS"),
    "hparams": (
        "dragline_perception.training.experiment",
        "main",
        "the DragNet hyper-parameter experiment (thesis Table 4.4)",
    ),
}

Subcommand = Callable[[list[str]], int]


class SubcommandUnavailable(Exception):
    """A registered subcommand's module or function does not exist (yet)."""


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser; it only names the subcommands, each parses its own options."""
    parser = argparse.ArgumentParser(
        prog="dragline",
        description="Walking-dragline perception and DEM excavation simulation.",
        epilog="Run 'dragline COMMAND --help' for the options of one command.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for name, (_, _, help_line) in SUBCOMMANDS.items():
        commands.add_parser(name, help=help_line, add_help=False)
    return parser


def _is_module_or_parent(missing: str | None, module_path: str) -> bool:
    """Whether the missing module is the registered one or a package above it."""
    return missing is not None and (module_path == missing or module_path.startswith(missing + "."))


def load_subcommand(name: str) -> Subcommand:
    """Import the function registered under ``name``.

    Raises:
        KeyError: ``name`` is not in :data:`SUBCOMMANDS`.
        SubcommandUnavailable: its module (or the package above it) or function does not
            exist. A module that exists but fails to import for another reason, such as a
            missing third-party dependency, raises its own error unchanged.
    """
    module_path, function_name, _ = SUBCOMMANDS[name]
    try:
        module = importlib.import_module(module_path)
    except ModuleNotFoundError as err:
        if not _is_module_or_parent(err.name, module_path):
            raise
        raise SubcommandUnavailable(
            f"'dragline {name}' is not available: module {module_path} is not installed"
        ) from err
    function = getattr(module, function_name, None)
    if not callable(function):
        raise SubcommandUnavailable(
            f"'dragline {name}' is not available: {module_path} has no function {function_name}"
        )
    return function


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``dragline [COMMAND [ARGS...]]``; returns the process exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in SUBCOMMANDS:
        try:
            subcommand = load_subcommand(args[0])
        except SubcommandUnavailable as err:
            print(f"dragline: error: {err}", file=sys.stderr)
            return 1
        return subcommand(args[1:])
    parser = build_parser()
    parser.parse_args(args)  # prints help and exits for --help; errors on an unknown command
    parser.print_help(sys.stderr)  # no command given
    return 2


if __name__ == "__main__":
    sys.exit(main())
