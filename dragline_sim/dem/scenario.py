"""TOML scenarios for the DEM engine: parse, validate, and build a :class:`Simulation`.

A scenario (SI units; every key is listed in ``scenarios/README.md``)::

    [simulation]
    name = "settle"            # run folder name
    steps = 20000
    time_step_safety = 0.1     # or dt_s = 1e-5
    gravity_m_per_s2 = [0.0, 0.0, -9.81]
    output_every = 500         # CSV row every N steps
    snapshot_every = 5000      # VTK frame every N steps (0: none)
    checkpoint_every = 10000   # checkpoint every N steps (0: only at the end)
    threads = 2
    local_damping = 0.0

    [particles]
    source = "deposit"         # "deposit" | "expand" | "random" | "file"
    count = 2000
    density_kg_per_m3 = 2500.0
    size = { kind = "uniform", r_min_m = 0.004, r_max_m = 0.006 }
    region_lo_m = [0.0, 0.0, 0.0]
    region_hi_m = [0.1, 0.1, 0.1]
    # file = "bed.csv"          # source = "file": CSV or LIGGGHTS/LAMMPS dump
    # target_porosity = 0.4     # source = "expand"

    [contact.ball]              # keys of LinearContactModel
    effective_modulus = 1.0e8
    friction = 0.5

    [box]                       # axis-aligned walls (optional)
    lo_m = [0.0, 0.0, 0.0]
    hi_m = [0.1, 0.1, 0.3]

    [[meshes]]                  # optional, any number
    file = "blade.stl"
    scale = 1.0
    linear_velocity_m_per_s = [0.1, 0.0, 0.0]
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dragline_sim.dem import packing, packing_io, size_distribution
from dragline_sim.dem.boundaries import Plane, RigidMotion, TriangleMesh, box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.insertion import insert_random
from dragline_sim.errors import ConfigError

SOURCES = ("deposit", "expand", "random", "file")
PLANE_REQUIRED = {"point_m", "normal"}
PLANE_OPTIONAL = {"velocity_m_per_s", "name", "contact", "servo_force_n",
                  "servo_gain_m_per_s_per_n", "servo_max_speed_m_per_s"}  # fmt: skip
MESH_REQUIRED = {"file"}
MESH_OPTIONAL = {"scale", "name", "contact", "linear_velocity_m_per_s",
                 "angular_velocity_rad_per_s", "center_m", "waypoint_times_s",
                 "waypoint_positions_m", "waypoint_rotations_rad"}  # fmt: skip


@dataclass(frozen=True)
class RunSettings:
    """The [simulation] table."""

    name: str = "run"
    steps: int = 10_000
    dt_s: float | None = None
    time_step_safety: float = 0.1
    gravity_m_per_s2: tuple[float, float, float] = (0.0, 0.0, -9.81)
    output_every: int = 500
    snapshot_every: int = 0
    checkpoint_every: int = 0
    threads: int | None = None
    local_damping: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario; ``source_dir`` resolves relative file paths."""

    settings: RunSettings
    particles: dict[str, Any]
    ball_model: LinearContactModel
    wall_model: LinearContactModel | None
    box: dict[str, Any] | None
    planes: list[dict[str, Any]] = field(default_factory=list)
    meshes: list[dict[str, Any]] = field(default_factory=list)
    source_dir: Path = Path(".")
    text: str = ""


def _table(data: dict, key: str, allowed: set[str], where: str) -> dict:
    table = data.get(key, {})
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: [{key}] must be a table")
    unknown = set(table) - allowed
    if unknown:
        raise ConfigError(
            f"{where}: unknown keys {sorted(unknown)} in [{key}]; valid: {sorted(allowed)}"
        )
    return table


def parse_scenario(text: str, source_dir: Path = Path("."), where: str = "scenario") -> Scenario:
    """Parse and validate scenario TOML text. Raises ConfigError naming the bad key."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: not valid TOML: {err}") from err
    unknown = set(data) - {"simulation", "particles", "contact", "box", "planes", "meshes"}
    if unknown:
        raise ConfigError(f"{where}: unknown tables {sorted(unknown)}")
    run = _table(data, "simulation", set(RunSettings.__dataclass_fields__), where)
    if "gravity_m_per_s2" in run:
        run["gravity_m_per_s2"] = tuple(float(g) for g in run["gravity_m_per_s2"])
    settings = RunSettings(**run)
    if settings.steps < 0:
        raise ConfigError(f"{where}: simulation.steps must be >= 0")
    particles = _table(
        data,
        "particles",
        {
            "source",
            "count",
            "density_kg_per_m3",
            "size",
            "region_lo_m",
            "region_hi_m",
            "file",
            "target_porosity",
            "settle_max_speed_m_per_s",
            "settle_max_steps",
        },
        where,
    )
    if particles.get("source", "deposit") not in SOURCES:
        raise ConfigError(f"{where}: particles.source must be one of {SOURCES}")
    if particles.get("source", "deposit") != "file" and "size" in particles:
        size_distribution.from_config(particles["size"])  # a bad size table fails here
    contact = data.get("contact", {})
    if "ball" not in contact:
        raise ConfigError(f"{where}: a [contact.ball] table is required")
    if set(contact) - {"ball", "wall"}:
        raise ConfigError(
            f"{where}: unknown [contact.*] tables {sorted(set(contact) - {'ball', 'wall'})}"
        )
    for kind, entries, required, optional in (
        ("planes", data.get("planes", []), PLANE_REQUIRED, PLANE_OPTIONAL),
        ("meshes", data.get("meshes", []), MESH_REQUIRED, MESH_OPTIONAL),
    ):
        for k, entry in enumerate(entries):
            missing = required - set(entry)
            unknown_keys = set(entry) - required - optional
            if missing or unknown_keys:
                raise ConfigError(
                    f"{where}: [[{kind}]] entry {k}: missing {sorted(missing)}, unknown "
                    f"{sorted(unknown_keys)}; valid keys: {sorted(required | optional)}"
                )
            if "contact" in entry:
                LinearContactModel.from_config(entry["contact"])
    ball = LinearContactModel.from_config(contact["ball"])
    wall = LinearContactModel.from_config(contact["wall"]) if "wall" in contact else None
    box = _table(data, "box", {"lo_m", "hi_m", "top"}, where) or None
    return Scenario(
        settings=settings,
        particles=particles,
        ball_model=ball,
        wall_model=wall,
        box=box,
        planes=list(data.get("planes", [])),
        meshes=list(data.get("meshes", [])),
        source_dir=source_dir,
        text=text,
    )


def load_scenario(path: str | Path) -> Scenario:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"scenario file {path} does not exist")
    return parse_scenario(path.read_text(), path.parent, str(path))


def boundaries(scenario: Scenario) -> tuple[list[Plane], list[TriangleMesh]]:
    """The scenario's planes (box walls first) and meshes, mesh files loaded and checked."""
    planes: list[Plane] = []
    if scenario.box:
        planes += box_walls(
            scenario.box["lo_m"], scenario.box["hi_m"], top=scenario.box.get("top", False)
        )
    for k, p in enumerate(scenario.planes):
        model = LinearContactModel.from_config(p["contact"]) if "contact" in p else None
        planes.append(
            Plane(
                point=p["point_m"],
                normal=p["normal"],
                velocity=p.get("velocity_m_per_s", (0, 0, 0)),
                model=model,
                name=p.get("name", f"plane{k}"),
                servo_force_n=p.get("servo_force_n"),
                servo_gain_m_per_s_per_n=p.get("servo_gain_m_per_s_per_n", 0.0),
                servo_max_speed_m_per_s=p.get("servo_max_speed_m_per_s", math.inf),
            )
        )
    meshes = []
    for m in scenario.meshes:
        path = Path(m["file"])
        path = path if path.is_absolute() else scenario.source_dir / path
        motion = RigidMotion(
            linear_velocity=m.get("linear_velocity_m_per_s", (0, 0, 0)),
            angular_velocity=m.get("angular_velocity_rad_per_s", (0, 0, 0)),
            center=m.get("center_m", (0, 0, 0)),
            times=m.get("waypoint_times_s"),
            positions=m.get("waypoint_positions_m"),
            rotations=m.get("waypoint_rotations_rad"),
        )
        model = LinearContactModel.from_config(m["contact"]) if "contact" in m else None
        meshes.append(
            TriangleMesh.load(
                path,
                scale=m.get("scale", 1.0),
                motion=motion,
                model=model,
                name=m.get("name", path.stem),
            )
        )
    return planes, meshes


def build_simulation(scenario: Scenario, progress: bool = False) -> Simulation:
    """Generate or load the particles as the scenario says and return a ready Simulation."""
    s = scenario.settings
    planes, meshes = boundaries(scenario)
    options = dict(
        gravity=s.gravity_m_per_s2,
        dt=s.dt_s,
        time_step_safety=s.time_step_safety,
        local_damping=s.local_damping,
        threads=s.threads,
    )
    position, radius, density, velocity = _initial_particles(scenario, options, progress)
    return Simulation(
        position,
        radius,
        density,
        velocity=velocity,
        ball_model=scenario.ball_model,
        wall_model=scenario.wall_model,
        planes=planes,
        meshes=meshes,
        **options,
    )


def _initial_particles(scenario: Scenario, options: dict, progress: bool):
    """(position (N, 3), radius (N,), density, velocity (N, 3) or None) from [particles]."""
    s = scenario.settings
    p = scenario.particles
    density = float(p.get("density_kg_per_m3", 2500.0))
    source = p.get("source", "deposit")
    if source == "file":
        path = Path(p["file"])
        loaded = packing_io.read_packing(path if path.is_absolute() else scenario.source_dir / path)
        rho = loaded.density if loaded.density is not None else density
        return loaded.position, loaded.radius, rho, loaded.velocity
    for key in ("count", "size", "region_lo_m", "region_hi_m"):
        if key not in p:
            raise ConfigError(f"particles.{key} is required for source = {source!r}")
    rng = np.random.default_rng(s.seed)
    radii = size_distribution.from_config(p["size"]).sample(int(p["count"]), rng)
    lo, hi = np.asarray(p["region_lo_m"], float), np.asarray(p["region_hi_m"], float)
    if source == "random":
        return insert_random(radii, lo, hi, rng), radii, density, None
    criteria = packing.SettleCriteria(
        max_speed_m_per_s=p.get("settle_max_speed_m_per_s", 0.02),
        max_steps=p.get("settle_max_steps", 400_000),
    )
    common = dict(
        wall_model=scenario.wall_model, rng=rng, criteria=criteria, progress=progress,
        local_damping=s.local_damping, threads=s.threads,
    )  # fmt: skip
    if source == "expand":
        if "target_porosity" not in p:
            raise ConfigError("particles.target_porosity is required for source = 'expand'")
        bed = packing.expand_to_porosity(
            radii, lo, hi, density, scenario.ball_model, float(p["target_porosity"]), **common
        )
    else:
        bed = packing.deposit_by_gravity(
            radii, lo, hi, density, scenario.ball_model, gravity=options["gravity"],
            dt=options["dt"], time_step_safety=options["time_step_safety"], **common,
        )  # fmt: skip
    return bed.position, bed.radius, density, bed.velocity
