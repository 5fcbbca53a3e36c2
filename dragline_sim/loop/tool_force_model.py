"""``dem_tool_force``: the force record of a tool moved through a bed, predicted by rerunning the
declared DEM set-up, with candidate effects rerun in the DEM (issue 21).

The dataset declares the set-up in its ``[model]`` table (SI units; docs/loop.md)::

    [model]
    name = "dem_tool_force"
    particles = "bed.csv"             # header id,x,y,z,radius,vx,vy,vz,wx,wy,wz
    density_kg_per_m3 = 2500.0
    box_lo_m = [0.0, 0.0, 0.0]        # walls on x, y and the floor; open top
    box_hi_m = [0.6, 0.2, 0.4]
    dt_s = 2e-5
    gravity_m_per_s2 = [0.0, 0.0, -9.81]
    time_column = "t_s"               # the condition holding each row's time (s since the
                                      # tool started moving); default "t_s"
    force_component = "x"             # the component the outcome column holds (x, y or z)
    [model.contact]                   # LinearContactModel keys; [model.wall_contact] for
    normal_stiffness = 2.0e4          # walls and tool (default: the same)
    [model.tool]
    mesh = "blade.stl"                # metres
    rest_s = 0.0                      # at rest in the bed before it moves
    velocity_m_per_s = [0.2, 0.0, 0.0]
    travel_s = 1.5

Each row is predicted by the mean force on the tool over its window, from the previous row's
time (0 for the first) to its own: the window the row spacing gives. Candidate effects, each a
grid of DEM runs from the declared point (override a grid with ``<effect>_grid = [...]``, the
effects offered with ``effects = [...]``), interpolated linearly in the effect's parameter:

- ``rolling_resistance``: mu_r on every contact, in LIGGGHTS's epsd2 form by default
  (``rolling_model = "type_c"`` for Ai et al.'s);
- ``cohesion``: contact-area (SJKR) cohesion of energy density k_c (J/m^3) on every contact;
- ``jkr_cohesion``: a JKR pull-off attraction of surface energy Gamma (J/m^2);
- ``contact_friction``: the particles' sliding friction mu;
- ``stiffness``: every spring stiffness times a factor;
- ``damping``: every dashpot times a factor.

Runs are sweep tasks (:func:`dragline_sim.sweep.run_sweep`, resumable in ``results``, default
``dem_runs.jsonl`` beside the dataset) keyed by a digest of everything they are made with: the
set-up, the bed file's and the mesh's contents, the row times and the simulator's code version;
so datasets that declare the same set-up share runs, and a killed loop resumes. Rows of a force
record are a time series: the loop holds them out in contiguous blocks (``holdout = "blocks"``).
"""

from __future__ import annotations

import csv
import hashlib
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from dragline_sim.errors import ConfigError
from dragline_sim.loop.model import Effect, LoopModel, Parameter, need_columns, need_setting
from dragline_sim.provenance import code_version, settings_key

log = logging.getLogger(__name__)

BED_COLUMNS = ("id", "x", "y", "z", "radius", "vx", "vy", "vz", "wx", "wy", "wz")
COMPONENTS = {"x": 0, "y": 1, "z": 2}
#: effect -> (parameter, unit, what it changes, default grid of values beside the declared one,
#: what else it changes that a force record of the tool may not show)
EFFECTS = {
    "rolling_resistance": (
        "rolling_friction", "-", "rolling resistance mu_r", (0.1, 0.2, 0.4),
        "the bed's surface after the pass (a steeper heap before the tool) and the angle of "
        "repose of a poured heap",
    ),
    "cohesion": (
        "cohesion_energy_density", "J/m^3", "SJKR cohesion k_c", (1e5, 3e5, 1e6),
        "the bed's tensile strength (a pull-off or slump test: dry grains have none) and "
        "material carried on the tool",
    ),
    "jkr_cohesion": (
        "surface_energy", "J/m^2", "JKR cohesion Gamma", (0.5, 1.0, 2.0),
        "the bed's tensile strength (a pull-off or slump test) and material carried on the tool",
    ),
    "contact_friction": (
        "friction", "-", "particle sliding friction mu", None,
        "the bed's shear strength at zero normal stress in a shear-box test (none without "
        "cohesion) and its angle of repose",
    ),
    "stiffness": (
        "stiffness_factor", "-", "all spring stiffnesses times", (0.5, 2.0),
        "the force's rise at the start of the push and the bed's settlement under its weight",
    ),
    "damping": (
        "damping_factor", "-", "all dashpots times", (0.5, 2.0),
        "the force's fluctuation in time and the restitution of a grain dropped on the bed",
    ),
}  # fmt: skip
MODEL_KEYS = (
    "name", "particles", "density_kg_per_m3", "box_lo_m", "box_hi_m", "dt_s",
    "gravity_m_per_s2", "time_column", "force_component", "contact", "wall_contact", "tool",
    "results", "threads", "rolling_model", "effects", "skin_m",
    *(f"{name}_grid" for name in EFFECTS),
)  # fmt: skip
TOOL_KEYS = ("mesh", "rest_s", "velocity_m_per_s", "travel_s")


def read_bed(path: Path) -> dict[str, np.ndarray]:
    """The bed file: columns of :data:`BED_COLUMNS` (m, m/s, rad/s), rows in id order."""
    if not path.is_file():
        raise ConfigError(f"bed file {path} does not exist")
    with path.open(newline="") as handle:
        reader = csv.DictReader(handle)
        missing = [c for c in BED_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ConfigError(f"bed file {path} lacks column(s) {missing}; needs {BED_COLUMNS}")
        rows = list(reader)
    if not rows:
        raise ConfigError(f"bed file {path} holds no particles")
    try:
        table = np.array([[float(r[c]) for c in BED_COLUMNS] for r in rows])
    except ValueError as err:
        raise ConfigError(f"bed file {path}: {err}") from err
    if not np.all(np.isfinite(table)):
        raise ConfigError(f"bed file {path} holds NaN or inf")
    table = table[np.argsort(table[:, 0], kind="stable")]
    return {c: table[:, k] for k, c in enumerate(BED_COLUMNS)}


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def contact_models(contact: dict, wall_contact: dict | None, change: dict):
    """(ball model, wall model) of the declared tables with an effect's ``change`` applied."""
    from dragline_sim.dem.contact import LinearContactModel

    def changed(table: dict, walls: bool) -> LinearContactModel:
        model = LinearContactModel.from_config(dict(table))
        updates = {}
        factor = change.get("stiffness_factor", 1.0)
        for key in ("normal_stiffness", "shear_stiffness", "effective_modulus"):
            if getattr(model, key) is not None and factor != 1.0:
                updates[key] = getattr(model, key) * factor
        factor = change.get("damping_factor", 1.0)
        for key in ("normal_damping_rate", "shear_damping_rate"):
            updates[key] = getattr(model, key) * factor
        for key in ("normal_damping_ratio", "shear_damping_ratio"):
            updates[key] = min(getattr(model, key) * factor, 0.99)
        for key in ("rolling_friction", "cohesion_energy_density", "surface_energy"):
            if key in change:
                updates[key] = change[key]
        if "rolling_friction" in change:
            updates["rolling_model"] = change.get("rolling_model", "epsd2")
        if "friction" in change and not walls:
            updates["friction"] = change["friction"]
        return replace(model, **updates)

    return changed(contact, False), changed(wall_contact or contact, True)


def tool_force_run(
    particles: str,
    density_kg_per_m3: float,
    box_lo_m: list[float],
    box_hi_m: list[float],
    dt_s: float,
    gravity_m_per_s2: list[float],
    contact: dict,
    wall_contact: dict | None,
    tool: dict,
    times_s: list[float],
    change: dict,
    threads: int = 2,
    skin_m: float | None = None,
    digests: dict | None = None,
    code_version: str = "",
) -> dict:
    """One DEM run of the declared set-up with ``change`` applied: the mean force (N, 3) on the
    tool over each window (t_{k-1}, t_k] of ``times_s`` (time since the tool started moving;
    t_0 = 0). ``digests`` and ``code_version`` only key the run (the code run is the code this
    process imported)."""
    from dragline_sim.dem.boundaries import RigidMotion, TriangleMesh, box_walls
    from dragline_sim.dem.engine import Simulation

    bed = read_bed(Path(particles))
    ball, walls = contact_models(contact, wall_contact, change)
    rest, travel = float(tool.get("rest_s", 0.0)), float(tool["travel_s"])
    velocity = np.asarray(tool["velocity_m_per_s"], dtype=float)
    # at rest until rest_s, then at the set velocity for travel_s, then held
    motion = RigidMotion(times=[rest, rest + travel], positions=[np.zeros(3), velocity * travel])
    mesh = TriangleMesh.load(tool["mesh"], name="tool", motion=motion, model=walls)
    sim = Simulation(
        np.column_stack([bed["x"], bed["y"], bed["z"]]),
        bed["radius"],
        density_kg_per_m3,
        ball_model=ball,
        wall_model=walls,
        velocity=np.column_stack([bed["vx"], bed["vy"], bed["vz"]]),
        spin=np.column_stack([bed["wx"], bed["wy"], bed["wz"]]),
        planes=box_walls(box_lo_m, box_hi_m, walls),
        meshes=[mesh],
        gravity=gravity_m_per_s2,
        dt=dt_s,
        skin=skin_m,
        spatial_sort_every=20,
        threads=threads,
    )
    started = time.perf_counter()
    sim.step(int(round(rest / dt_s)))
    done = 0
    means = []
    for t in times_s:
        steps = int(round(t / dt_s)) - done
        if steps < 1:
            raise ConfigError(f"row times must increase by at least one step dt = {dt_s} s")
        total = np.zeros(3)
        for _ in range(steps):
            sim.step()
            total += sim.boundary_forces()["tool"][0]
        done += steps
        means.append((total / steps).tolist())
    return {"time_s": list(times_s), "force_N": means, "wall_time_s": time.perf_counter() - started}


def run_key(params: dict) -> str:
    """The digest a run is keyed by: all its settings, with the bed and mesh files by their
    contents (``digests``) rather than their paths, so that datasets in other folders that
    declare the same set-up share the run."""
    tool = {k: v for k, v in params["tool"].items() if k != "mesh"}
    return settings_key({**params, "particles": "", "tool": tool})


class ToolForceModel(LoopModel):
    """The force record of a tool in a bed, rerun in the DEM (module docstring)."""

    name = "dem_tool_force"
    description = (
        "the force on a tool moved through a bed: the declared DEM set-up rerun, each row the "
        "mean force over its time window"
    )
    holdout = "blocks"

    @classmethod
    def from_dataset(cls, dataset, progress: bool = True, grid_run=None):
        source = dataset.source.parent if dataset.source else Path(".")
        config = dataset.model_config
        column = config.get("time_column", "t_s")
        need_columns(dataset.condition_values(), (column,), cls.name)
        return cls(config, np.asarray(dataset.table[column], float), source, progress, grid_run)

    def __init__(self, config: dict, times_s: np.ndarray, source_dir: Path = Path("."),
                 progress: bool = True, grid_run=None) -> None:  # fmt: skip
        from dragline_sim.sweep import Task, load_results, run_sweep

        unknown = sorted(set(config) - set(MODEL_KEYS))
        if unknown:
            raise ConfigError(f"model {self.name}: unknown setting(s) {unknown}; valid: "
                              f"{sorted(MODEL_KEYS)}")  # fmt: skip
        tool = dict(need_setting(config, "tool", self.name))
        bad_tool = sorted(set(tool) - set(TOOL_KEYS))
        if bad_tool:
            raise ConfigError(f"model {self.name}: unknown [model.tool] key(s) {bad_tool}")
        for key in ("mesh", "velocity_m_per_s", "travel_s"):
            need_setting(tool, key, f"{self.name} [model.tool]")

        def here(value) -> Path:
            path = Path(value)
            return path if path.is_absolute() else source_dir / path

        particles = here(need_setting(config, "particles", self.name))
        tool["mesh"] = str(here(tool["mesh"]))
        for what, path in (("particles", particles), ("tool mesh", Path(tool["mesh"]))):
            if not path.is_file():
                raise ConfigError(f"model {self.name}: the {what} file {path} does not exist")
        self.time_column = config.get("time_column", "t_s")
        component = config.get("force_component", "x")
        if component not in COMPONENTS:
            raise ConfigError(f"force_component must be one of {sorted(COMPONENTS)}")
        self.component = COMPONENTS[component]
        self.times = np.unique(np.asarray(times_s, dtype=float))
        if len(self.times) != len(times_s) or not np.all(self.times > 0):
            raise ConfigError(f"model {self.name}: row times must be distinct and positive")
        if self.times[-1] > float(tool["travel_s"]) + 1e-12:
            raise ConfigError(f"model {self.name}: rows after the tool's travel_s")
        dt = float(need_setting(config, "dt_s", self.name))
        if not dt > 0 or np.any(np.diff(np.round(np.concatenate([[0.0], self.times]) / dt)) < 1):
            raise ConfigError(
                f"model {self.name}: each row's window must hold at least one step dt_s = {dt} s"
            )
        contact = dict(need_setting(config, "contact", self.name))
        wall_contact = config.get("wall_contact")
        ball, _ = contact_models(contact, wall_contact, {})  # checks the tables now
        self.declared_friction = ball.friction
        from dragline_sim.dem.contact import ROLLING_MODELS

        self.rolling_model = config.get("rolling_model", "epsd2")
        if self.rolling_model not in ROLLING_MODELS:
            raise ConfigError(f"model {self.name}: rolling_model must be one of {ROLLING_MODELS}")
        offered = list(config.get("effects", list(EFFECTS)))
        for name in offered:
            if name not in EFFECTS:
                raise ConfigError(f"model {self.name}: unknown effect {name!r}; "
                                  f"known: {list(EFFECTS)}")  # fmt: skip
        import dragline_sim.dem.engine  # noqa: F401  (the code the version digests)

        version = code_version()
        base = {
            "particles": str(particles),
            "density_kg_per_m3": float(need_setting(config, "density_kg_per_m3", self.name)),
            "box_lo_m": [float(v) for v in need_setting(config, "box_lo_m", self.name)],
            "box_hi_m": [float(v) for v in need_setting(config, "box_hi_m", self.name)],
            "dt_s": dt,
            "gravity_m_per_s2": [float(v) for v in config.get("gravity_m_per_s2", [0, 0, -9.81])],
            "contact": contact,
            "wall_contact": wall_contact,
            "tool": tool,
            "times_s": self.times.tolist(),
            "threads": int(config.get("threads", 2)),
            "skin_m": config.get("skin_m"),
            "digests": {"particles": _file_digest(particles),
                        "mesh": _file_digest(Path(tool["mesh"]))},  # fmt: skip
            "code_version": version,
        }
        self.grids: dict[str, list[float]] = {}
        changes = {}
        for name in offered:
            parameter, _, _, default, _ = EFFECTS[name]
            start = self._declared_value(name)
            grid = config.get(f"{name}_grid", default)
            if grid is None:  # contact friction: +- around the declared mu
                grid = (0.5 * start, 1.5 * start)
            values = sorted({start, *(float(v) for v in grid)})
            self.grids[name] = values
            for value in values:
                change = {} if value == start else {parameter: value}
                if parameter == "rolling_friction" and value != start:
                    change["rolling_model"] = self.rolling_model
                changes[(name, value)] = change
        tasks = {}
        self.keys = {}
        changes.setdefault(("declared", 0.0), {})
        for (name, value), change in changes.items():
            params = {**base, "change": change}
            label = f"{name}={value:g}" if change else "declared"
            key = f"{label},settings={run_key(params)}"
            tasks[key] = Task(key, params)
            self.keys[(name, value)] = key
        self.declared_key = self.keys[("declared", 0.0)]
        results = here(config.get("results", "dem_runs.jsonl"))
        # a run finished for another dataset of the same set-up (its params name that dataset's
        # files, the key their contents) is read, not handed to the sweep again
        finished = load_results(results) if results.exists() else []
        by_key = {r["key"]: r["result"] for r in finished if r["key"] in tasks and r.get("result")}
        reused = set(by_key)
        todo = [task for key, task in tasks.items() if key not in by_key]
        if todo:
            records = run_sweep(
                grid_run or tool_force_run, todo, results, workers=1, threads_per_task=None,
                progress=progress, description="dem_tool_force runs",
            )  # fmt: skip
            by_key.update({r["key"]: r["result"] for r in records if r.get("result")})
        failed = [k for k in tasks if k not in by_key]
        if failed:
            raise ConfigError(f"model {self.name}: DEM runs failed: {failed} ({results})")
        self.forces = {k: np.asarray(by_key[k]["force_N"], float)[:, self.component]
                       for k in tasks}  # fmt: skip
        self.cache = {
            "results": str(results),
            "code_version": version,
            "runs": len(tasks),
            "runs_reused": len(reused),
            "runs_computed": len(tasks) - len(reused),
        }
        self.effects = tuple(
            Effect(
                name,
                f"{EFFECTS[name][2]} (DEM grid {self.grids[name]})",
                (Parameter(EFFECTS[name][0], self._declared_value(name),
                           min(self.grids[name]), max(self.grids[name]),
                           EFFECTS[name][1]),),  # fmt: skip
                observable=EFFECTS[name][4],
            )
            for name in offered
        )

    def _declared_value(self, name: str) -> float:
        if name == "contact_friction":
            return self.declared_friction
        if name in ("stiffness", "damping"):
            return 1.0
        return 0.0

    def combinable(self, effects) -> bool:
        """One effect at a time: each grid varies one parameter from the declared point."""
        return len(effects) <= 1

    def extra_figures(self, params_before, params_after, effects) -> dict:
        return {"dem_runs": dict(self.cache), "grids": dict(self.grids)}

    def predict(self, conditions, params, effects):
        rows = np.searchsorted(self.times, np.asarray(conditions[self.time_column], float))
        if not effects:
            return self.forces[self.declared_key][rows]
        name = effects[0]
        grid = self.grids[name]
        value = float(params[EFFECTS[name][0]])
        table = np.array([self.forces[self.keys[(name, v)]] for v in grid])  # (G, T)
        at = np.array([np.interp(value, grid, table[:, k]) for k in range(table.shape[1])])
        return at[rows]
