"""The two packages import in one direction, and onboard perception never imports offline code.

- ``dragline_sim`` (offline DEM and loop) never imports ``dragline_perception``: what it needs
  of perception (the stereo loop model, ``dragline`` subcommands) it finds through entry
  points (``setup.py``: ``dragline.loop_models``, ``dragline.commands``).
- The onboard perception modules (what the ``detector`` node runs) never import the offline
  folders ``data/``, ``training/`` or ``evaluation/``; records and box operations both sides
  share live in ``dragline_perception/core``.

Imports are read from the source (AST), as ``test/sim/dem/test_dem_layers.py`` does for the
DEM, so an import inside a function counts too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SIM = REPO / "dragline_sim"
PERCEPTION = REPO / "dragline_perception"
ONBOARD = ("core", "detection", "ranging", "node", "pipeline.py", "results.py", "images.py",
           "config.py", "errors.py")  # fmt: skip
OFFLINE = ("data", "training", "evaluation")


def _modules(root: Path, parts: tuple[str, ...] = ()) -> list[Path]:
    paths = [root / part for part in parts] if parts else [root]
    files = []
    for path in paths:
        files += sorted(path.rglob("*.py")) if path.is_dir() else [path]
    return files


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, absolute names (relative imports resolved)."""
    package = ".".join(path.relative_to(REPO).with_suffix("").parts[:-1])
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, base] if base else parent)
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def _name(path: Path) -> str:
    return str(path.relative_to(REPO))


@pytest.mark.parametrize("path", _modules(SIM), ids=_name)
def test_sim_never_imports_perception(path: Path) -> None:
    bad = sorted(n for n in _imports(path) if n.split(".")[0] == "dragline_perception")
    assert not bad, f"{_name(path)} imports {bad}; find it through an entry point instead"


@pytest.mark.parametrize("path", _modules(PERCEPTION, ONBOARD), ids=_name)
def test_onboard_perception_never_imports_offline_code(path: Path) -> None:
    offline = tuple(f"dragline_perception.{part}" for part in OFFLINE)
    bad = sorted(n for n in _imports(path) if n in offline or n.startswith(
        tuple(f"{o}." for o in offline)))  # fmt: skip
    assert not bad, f"{_name(path)} (onboard) imports {bad}; move what it needs to core/"


def test_the_onboard_list_names_real_modules() -> None:
    assert all((PERCEPTION / part).exists() for part in ONBOARD + OFFLINE)
