"""The DEM package imports in one direction: no module imports one from a higher layer.

Reference: the layer order documented in docs/simulation.md ("Layers") and
dragline_sim/__init__.py.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

DEM = Path(__file__).parents[3] / "dragline_sim" / "dem"
LAYER = {
    # leaf utilities: pure numpy/stdlib, used by any layer
    "size_distribution": 0, "insertion": 0, "packing_io": 0, "output": 0,
    "analysis": 0, "history": 0,
    # the engine, bottom to top
    "geometry": 1, "pieces": 1, "contact": 2, "effects": 2, "neighbours": 3, "law": 3,
    "forces": 4, "integrate": 4,
    "boundaries": 5, "engine": 6, "packing": 7, "scenario": 8, "run": 9,
}  # fmt: skip


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            module = node.module
            if module == "dragline_sim.dem":
                names.update(alias.name for alias in node.names)
            elif module.startswith("dragline_sim.dem."):
                names.add(module.split(".")[2])
        elif isinstance(node, ast.Import):
            names.update(a.name.split(".")[2] for a in node.names
                         if a.name.startswith("dragline_sim.dem."))  # fmt: skip
    return names


@pytest.mark.parametrize("module", sorted(LAYER))
def test_module_imports_only_lower_layers(module: str) -> None:
    for imported in _imports(DEM / f"{module}.py"):
        assert LAYER[imported] < LAYER[module] or LAYER[imported] == 0, (
            f"dem.{module} (layer {LAYER[module]}) imports dem.{imported} (layer {LAYER[imported]})"
        )


def test_every_module_has_a_layer() -> None:
    modules = {p.stem for p in DEM.glob("*.py")} - {"__init__"}
    assert modules == set(LAYER)
