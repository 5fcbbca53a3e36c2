"""The one ``dragline`` command. Each subcommand is imported only when it is run.

A subcommand is a function ``main(argv: list[str]) -> int`` that parses its own arguments with
argparse (``prog="dragline <name>"``), so ``dragline <name> --help`` shows that subcommand's
help. Subcommands are entry points of the group :data:`GROUP` (``setup.py`` declares the
built-in ones), so any installed package adds one with a line in its own metadata, e.g.
``"dragline.commands": ["survey = my_package.survey:main"]``. The help line ``dragline --help``
shows is the first sentence of that function's docstring (else its module's), read from the
source without importing it.

Importing this module imports neither ``rclpy`` nor ``torch``: ``dragline --help`` is instant.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import importlib.util
import re
import sys
from collections.abc import Callable, Sequence
from importlib.metadata import EntryPoint, entry_points

__all__ = ["GROUP", "build_parser", "commands", "help_line", "load_subcommand", "main"]

GROUP = "dragline.commands"

Subcommand = Callable[[list[str]], int]


class SubcommandUnavailable(Exception):
    """A registered subcommand's module or function does not exist (yet)."""


def commands() -> dict[str, EntryPoint]:
    """The registered subcommands by name, in the order ``--help`` lists them."""
    return {ep.name: ep for ep in entry_points(group=GROUP)}


_PREFIX = re.compile(r"^``dragline [\w-]+``:\s*")


def _first_line(text: str | None) -> str:
    """The first sentence of a docstring's first paragraph, without a ``dragline NAME``: lead."""
    if not text or not text.strip():
        return ""
    paragraph = " ".join(text.strip().split("\n\n")[0].split())
    sentence = _PREFIX.sub("", paragraph).split(". ")[0].rstrip(".")
    return sentence[:1].lower() + sentence[1:] if sentence[1:2].islower() else sentence


def help_line(entry: EntryPoint) -> str:
    """The first docstring sentence of the entry point's function, else of its module ("" when
    neither has one or the source cannot be found); the module is parsed, not imported."""
    try:
        spec = importlib.util.find_spec(entry.module)
    except (ImportError, ValueError):
        return ""
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return ""
    try:
        with open(spec.origin, encoding="utf-8") as handle:
            tree = ast.parse(handle.read())
    except (OSError, SyntaxError):
        return ""
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == entry.attr:
            line = _first_line(ast.get_docstring(node))
            if line:
                return line
    return _first_line(ast.get_docstring(tree))


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser; it only names the subcommands, each parses its own options."""
    parser = argparse.ArgumentParser(
        prog="dragline",
        description="Walking-dragline perception and DEM excavation simulation.",
        epilog="Run 'dragline COMMAND --help' for the options of one command.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    for name, entry in commands().items():
        subparsers.add_parser(name, help=help_line(entry), add_help=False)
    return parser


def _is_module_or_parent(missing: str | None, module_path: str) -> bool:
    """Whether the missing module is the registered one or a package above it."""
    return missing is not None and (module_path == missing or module_path.startswith(missing + "."))


def load_subcommand(name: str) -> Subcommand:
    """Import the function registered under ``name``.

    Raises:
        KeyError: no subcommand ``name`` is registered.
        SubcommandUnavailable: its module (or the package above it) or function does not
            exist. A module that exists but fails to import for another reason, such as a
            missing third-party dependency, raises its own error unchanged.
    """
    entry = commands()[name]
    module_path, function_name = entry.module, entry.attr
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
    if args and args[0] in commands():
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
