"""Force records of a blade pushed through a bed, made by LIGGGHTS 3.8, as loop datasets.

A "measured" record made by another code from a declared set-up: LIGGGHTS settles a bed (the
comparison set-up of :mod:`dragline_sim.peers.compare`, dry), then pushes the flat blade through
it with an effect the declaration may leave out (``rolling_friction epsd2``, ``cohesion sjkr``).
The folder gets what a lab would hand over: the settled bed (``bed.csv``, at rest, no contact
history: :func:`settle_bed` writes it, and the dataset names it where it is), ``blade.stl``,
``forces.csv`` (the blade force averaged over each window, ``t_s`` the window's end since the
blade started) and ``dataset.toml`` declaring the dry set-up for the ``dem_tool_force`` model;
the LIGGGHTS decks and logs stay in ``liggghts/`` so the data can be remade (the dumps and
data files there are large: the generator remakes them). Used by the loop's tests (CI-sized)
and by ``bench/tool_force_loop.py`` (``docs/reports/loop``).
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from dragline_sim.dem.analysis import bed_height
from dragline_sim.files import write_bytes, write_csv_rows, write_text
from dragline_sim.loop.tool_force_model import read_bed
from dragline_sim.peers.compare import (
    ComparisonSetup,
    flat_blade,
    initial_bed,
    liggghts_blade,
    liggghts_run,
)


def settle_bed(setup: ComparisonSetup, folder: Path, ranks: int = 2) -> Path:
    """LIGGGHTS settles ``setup``'s lattice for ``setup.settle_steps``; writes ``bed.csv``."""
    folder.mkdir(parents=True, exist_ok=True)
    start, radius = initial_bed(setup)
    settled, _ = liggghts_run(setup, start, setup.settle_steps, folder / "liggghts" / "settle",
                              ranks=ranks)  # fmt: skip
    rows = [
        [i + 1, *settled[i], radius[i], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        for i in range(len(settled))
    ]
    path = folder / "bed.csv"
    header = ["id", "x", "y", "z", "radius", "vx", "vy", "vz", "wx", "wy", "wz"]
    write_csv_rows(path, [header, *rows])
    return path


def _contact_toml(setup: ComparisonSetup) -> str:
    m = replace(setup, rolling_friction=0.0, cohesion_energy_density=0.0).engine_model()
    keys = ("normal_stiffness", "shear_stiffness", "normal_damping_rate", "shear_damping_rate",
            "friction")  # fmt: skip
    lines = [f"{k} = {float(getattr(m, k))!r}" for k in keys]
    lines += [f'shear_dashpot = "{m.shear_dashpot}"', f'friction_limit = "{m.friction_limit}"']
    return "\n".join(lines)


def make_record(
    folder: str | Path,
    setup: ComparisonSetup,
    bed_csv: Path,
    *,
    rolling_friction: float = 0.0,
    cohesion_energy_density: float = 0.0,
    density_kg_per_m3: float | None = None,
    windows: int = 20,
    ranks: int = 2,
    name: str = "liggghts_blade",
    model_extra: str = "",
) -> Path:
    """LIGGGHTS pushes the blade through ``bed_csv`` with the given effects; writes the dataset
    (the declared set-up: ``setup``'s dry law) into ``folder``; returns ``dataset.toml``.
    ``model_extra``: more ``[model]`` lines (TOML), e.g. the effects offered and their grids;
    ``density_kg_per_m3``: the grains' true density in LIGGGHTS's run (the declaration keeps
    ``setup``'s), an effect no candidate of the model represents."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    bed = read_bed(Path(bed_csv))  # the reader the dem_tool_force model uses
    position, radius = np.column_stack([bed["x"], bed["y"], bed["z"]]), bed["radius"]
    # the dataset names the bed where it is (datasets of one bed share one file)
    particles = Path(os.path.relpath(Path(bed_csv).resolve(), folder.resolve())).as_posix()
    hidden = replace(setup, rolling_friction=rolling_friction,
                     cohesion_energy_density=cohesion_energy_density)  # fmt: skip
    if density_kg_per_m3 is not None:
        hidden = replace(hidden, density_kg_per_m3=density_kg_per_m3)
    blade = flat_blade(setup, bed_height(position, radius))
    workdir = folder / "liggghts" / "push"
    t, force, _ = liggghts_blade(hidden, position, blade, workdir, windows, ranks)
    write_bytes(folder / "blade.stl", (workdir / "blade.stl").read_bytes())
    rows = [[float(a), float(f[0])] for a, f in zip(t, force, strict=True)]
    write_csv_rows(folder / "forces.csv", [["t_s", "fx_N"], *rows])
    lo, hi = setup.box()
    travel = float(t[-1])
    text = f'''[dataset]
name = "{name}"
description = """A flat blade pushed through a bed of {len(position)} spheres by LIGGGHTS 3.8
(decks in liggghts/): the mean blade force over each window. Made by
dragline_sim.peers.tool_force_record; the declaration below is the dry set-up."""
data = "forces.csv"
metric = "rmse"
order = "t_s"

[outcome]
column = "fx_N"
unit = "N"
description = "horizontal force of the bed on the blade (negative: resisting its motion)"

[conditions]
t_s = {{ unit = "s", description = "end of the window, time since the blade started" }}

[model]
name = "dem_tool_force"
particles = "{particles}"
density_kg_per_m3 = {setup.density_kg_per_m3!r}
box_lo_m = {[float(v) for v in lo]}
box_hi_m = {[float(v) for v in hi]}
dt_s = {setup.dt_s!r}
gravity_m_per_s2 = [0.0, 0.0, -9.81]
skin_m = {setup.skin_m!r}
{model_extra}
[model.contact]
{_contact_toml(setup)}

[model.tool]
mesh = "blade.stl"
rest_s = 0.0
velocity_m_per_s = [{setup.blade_speed_m_per_s!r}, 0.0, 0.0]
travel_s = {travel!r}
'''
    path = folder / "dataset.toml"
    write_text(path, text)
    return path
