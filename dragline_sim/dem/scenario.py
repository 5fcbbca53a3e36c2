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
from dragline_sim.files import OutputNameError, check_output_name

SOURCES = ("deposit", "expand", "random", "file")
PLANE_REQUIRED = {"point_m", "normal"}
PLANE_OPTIONAL = {"velocity_m_per_s", "name", "contact", "servo_force_n",
                  "servo_gain_m_per_s_per_n", "servo_max_speed_m_per_s"}  # fmt: skip
MESH_REQUIRED = {"file"}
MESH_OPTIONAL = {"scale", "name", "contact", "linear_velocity_m_per_s",
                 "angular_velocity_rad_per_s", "center_m", "waypoint_times_s",
                 "waypoint_positions_m", "waypoint_rotations_rad"}  # fmt: skip
CONTACT_CHOICES = {"normal_spring", "normal_dashpot", "shear_dashpot", "friction_limit"}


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
    spatial_sort_every: int = 0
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
        run["gravity_m_per_s2"] = tuple(
            _vector(run["gravity_m_per_s2"], "simulation.gravity_m_per_s2", where)
        )
    settings = RunSettings(**run)
    _check_settings(settings, where)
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
    _check_particles(particles, where)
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
                _contact_model(entry["contact"], f"[[{kind}]] entry {k} contact", where)
            _check_boundary(kind, k, entry, where)
    ball = _contact_model(contact["ball"], "[contact.ball]", where)
    wall = _contact_model(contact["wall"], "[contact.wall]", where) if "wall" in contact else None
    box = _table(data, "box", {"lo_m", "hi_m", "top"}, where) or None
    if box:
        _check_region(box, "box", "lo_m", "hi_m", where)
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


def _fail(where: str, field: str, what: str, value: Any) -> ConfigError:
    return ConfigError(f"{where}: {field} must be {what}, got {value!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _positive(value: Any, field: str, where: str) -> None:
    if not (_is_number(value) and value > 0):
        raise _fail(where, field, "a positive finite number", value)


def _int_at_least(value: Any, low: int, field: str, where: str) -> None:
    if not (_is_int(value) and value >= low):
        raise _fail(where, field, f"an integer >= {low}", value)


def _vector(value: Any, field: str, where: str) -> list[float]:
    """Three finite numbers (a position or vector in SI), as floats."""
    if not (isinstance(value, list | tuple) and len(value) == 3 and all(map(_is_number, value))):
        raise _fail(where, field, "three finite numbers [x, y, z]", value)
    return [float(v) for v in value]


def _check_settings(s: RunSettings, where: str) -> None:
    """The [simulation] table: a safe run name, counts and intervals, a positive time step."""
    try:
        check_output_name(s.name, "simulation.name")
    except OutputNameError as err:
        raise ConfigError(f"{where}: {err}") from err
    for field_name in (
        "steps", "output_every", "snapshot_every", "checkpoint_every", "spatial_sort_every",
        "seed",
    ):  # fmt: skip
        _int_at_least(getattr(s, field_name), 0, f"simulation.{field_name}", where)
    if s.dt_s is not None:
        _positive(s.dt_s, "simulation.dt_s (time step, s)", where)
    if not (_is_number(s.time_step_safety) and 0 < s.time_step_safety <= 1):
        raise _fail(where, "simulation.time_step_safety", "in (0, 1]", s.time_step_safety)
    if s.threads is not None:
        _int_at_least(s.threads, 1, "simulation.threads", where)
    if not (_is_number(s.local_damping) and 0 <= s.local_damping < 1):
        raise _fail(where, "simulation.local_damping", "in [0, 1)", s.local_damping)


def _check_particles(p: dict, where: str) -> None:
    """The [particles] table: what a non-file source needs, and physical values."""
    source = p.get("source", "deposit")
    if source == "file":
        if not (isinstance(p.get("file"), str) and p["file"]):
            raise _fail(where, "particles.file (source = 'file')", "a file name", p.get("file"))
    else:
        for key in ("count", "size", "region_lo_m", "region_hi_m"):
            if key not in p:
                raise ConfigError(f"{where}: particles.{key} is required for source = {source!r}")
        _int_at_least(p["count"], 1, "particles.count (number of particles)", where)
        try:
            size_distribution.from_config(p["size"])
        except ConfigError as err:
            raise ConfigError(f"{where}: particles.size: {err}") from err
        _check_region(p, "particles", "region_lo_m", "region_hi_m", where)
    if "density_kg_per_m3" in p:
        _positive(p["density_kg_per_m3"], "particles.density_kg_per_m3", where)
    if "target_porosity" in p and not (
        _is_number(p["target_porosity"]) and 0 < p["target_porosity"] < 1
    ):
        raise _fail(where, "particles.target_porosity", "in (0, 1)", p["target_porosity"])
    if "settle_max_speed_m_per_s" in p:
        _positive(p["settle_max_speed_m_per_s"], "particles.settle_max_speed_m_per_s", where)
    if "settle_max_steps" in p:
        _int_at_least(p["settle_max_steps"], 1, "particles.settle_max_steps", where)


def _check_region(table: dict, name: str, lo_key: str, hi_key: str, where: str) -> None:
    """Corners ``table[lo_key]``, ``table[hi_key]``: three numbers each, hi above lo."""
    field_lo, field_hi = f"{name}.{lo_key}", f"{name}.{hi_key}"
    if lo_key not in table or hi_key not in table:
        raise ConfigError(f"{where}: {field_lo} and {field_hi} are both required")
    lo = _vector(table[lo_key], field_lo, where)
    hi = _vector(table[hi_key], field_hi, where)
    if not all(h > low for low, h in zip(lo, hi, strict=True)):
        raise ConfigError(f"{where}: {field_hi} {hi} must lie above {field_lo} {lo} on every axis")


def _check_boundary(kind: str, index: int, entry: dict, where: str) -> None:
    """A [[planes]] entry's point and normal, a [[meshes]] entry's scale."""
    field_prefix = f"[[{kind}]] entry {index}:"
    if kind == "planes":
        _vector(entry["point_m"], f"{field_prefix} point_m", where)
        normal = _vector(entry["normal"], f"{field_prefix} normal", where)
        if not any(normal):
            raise _fail(where, f"{field_prefix} normal", "a non-zero vector", entry["normal"])
    elif "scale" in entry:
        _positive(entry["scale"], f"{field_prefix} scale", where)


def _contact_model(config: Any, table: str, where: str) -> LinearContactModel:
    """A LinearContactModel from a contact table; errors name the table and the key."""
    if not isinstance(config, dict):
        raise ConfigError(f"{where}: {table} must be a table")
    for key, value in config.items():
        if key not in CONTACT_CHOICES and not (_is_number(value) or value == math.inf):
            raise _fail(where, f"{table} {key}", "a number", value)
    try:
        return LinearContactModel.from_config(config)
    except ConfigError as err:
        raise ConfigError(f"{where}: {table}: {err}") from err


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
        spatial_sort_every=s.spatial_sort_every,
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
