"""The triaxial package imports in one direction: no module imports one from a higher layer.

Reference: the layer order documented in dragline_sim/triaxial/__init__.py.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[3] / "dragline_sim" / "triaxial"
LAYER = {
    "settings": 0, "properties": 0, "cell": 1, "specimen": 2, "loading": 3, "plots": 4,
    "experiment": 5,
}  # fmt: skip


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module.startswith("dragline_sim.triaxial."):
                names.add(node.module.split(".")[2])
            elif node.module == "dragline_sim.triaxial":
                names.update(alias.name for alias in node.names)
    return names


@pytest.mark.parametrize("module", sorted(LAYER))
def test_module_imports_only_lower_layers(module: str) -> None:
    for imported in _imports(PACKAGE / f"{module}.py"):
        assert LAYER[imported] < LAYER[module], f"triaxial.{module} imports triaxial.{imported}"


def test_every_module_has_a_layer() -> None:
    assert {p.stem for p in PACKAGE.glob("*.py")} - {"__init__"} == set(LAYER)
