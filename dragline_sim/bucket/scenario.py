"""Bucket-fill scenarios as TOML (SI units). Every key, with its default::

    [run]
    name = "newlands"             # run folder name
    seed = 0                      # the bed's random seed
    threads = 2
    time_step_safety = 0.1        # dt = safety * min sqrt(m/k)
    measure_every_s = 0.05        # one CSV row (payload, forces, zones) every ...
    snapshot_every_s = 1.0        # VTK frames for ParaView (0: none)
    checkpoint_every_s = 2.0      # resumable state
    alpha_f = "1 - fill"          # eq. 3.35's limiting factor: a number in [0, 1] or "1 - fill"

    [bucket]
    preset = "esco_mark_iv"       # or file = "bucket.stl" with rated_capacity_m3
    scale = 1.0                   # preset: geometric scale; file: file units -> metres
    capacity_m3 = 42.8            # preset: struck (= rated) capacity; sets the side inclination
    mass_kg = 37000.0             # empty bucket (Table 3.5: 37 t)
    # any BucketDesign field overrides the preset, e.g. side_inclination_deg = 12.0

    [formation]                   # FormationSpec fields; Table 3.5's Rangal values by default
    bulk_density_kg_per_m3 = 1900.0
    radius_scale = 1.0            # particle coarsening (explicit)
    stiffness_scale = 1.0         # E* scaling (explicit)
    size = { kind = "uniform", r_min_m = 0.025, r_max_m = 0.2 }

    [bin]                         # BinSpec fields, plus:
    calibration_region_m = 1.0    # side of the three bulk-density cubes

    [drag]                        # DragSpec fields
    speed_m_per_s = 1.75
    engagement_depth_m = 0.5
    pitch_deg = 10.0
    drag_lengths = 4.0

Unknown keys are errors (a typo must not pass silently).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from dragline_sim.bucket.drag import DragSpec
from dragline_sim.bucket.formation import BinSpec, FormationSpec
from dragline_sim.errors import ConfigError
from dragline_sim.files import OutputNameError, check_output_name

RUN_DEFAULTS = {
    "name": "bucket_fill",
    "seed": 0,
    "threads": 2,
    "time_step_safety": 0.1,
    "measure_every_s": 0.05,
    "snapshot_every_s": 1.0,
    "checkpoint_every_s": 2.0,
    "alpha_f": "1 - fill",
}
BUCKET_KEYS = {"preset", "file", "scale", "capacity_m3", "rated_capacity_m3", "mass_kg"}
PRESETS = ("esco_mark_iv",)


@dataclass(frozen=True)
class RunSettings:
    name: str = RUN_DEFAULTS["name"]
    seed: int = RUN_DEFAULTS["seed"]
    threads: int = RUN_DEFAULTS["threads"]
    time_step_safety: float = RUN_DEFAULTS["time_step_safety"]
    measure_every_s: float = RUN_DEFAULTS["measure_every_s"]
    snapshot_every_s: float = RUN_DEFAULTS["snapshot_every_s"]
    checkpoint_every_s: float = RUN_DEFAULTS["checkpoint_every_s"]
    alpha_f: float | str = RUN_DEFAULTS["alpha_f"]

    def __post_init__(self) -> None:
        try:
            check_output_name(self.name, "[run] name")
        except OutputNameError as err:
            raise ConfigError(str(err)) from err
        for name in ("seed", "threads"):
            value, low = getattr(self, name), 0 if name == "seed" else 1
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ConfigError(f"[run] {name} must be an integer >= {low}, got {value!r}")
        if not 0.0 < self.time_step_safety <= 0.5:
            raise ConfigError(f"time_step_safety must lie in (0, 0.5], got {self.time_step_safety}")
        if not self.measure_every_s > 0:
            raise ConfigError(f"measure_every_s must be positive, got {self.measure_every_s}")
        for name in ("snapshot_every_s", "checkpoint_every_s"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}")
        if isinstance(self.alpha_f, str):
            if self.alpha_f != "1 - fill":
                raise ConfigError(
                    f'alpha_f must be a number in [0, 1] or "1 - fill", got {self.alpha_f!r}'
                )
        elif not 0.0 <= self.alpha_f <= 1.0:
            raise ConfigError(f"alpha_f must lie in [0, 1], got {self.alpha_f}")

    def alpha(self, fill_factor: float) -> float:
        """alpha_f of eq. 3.35 at a fill factor: "1 - fill" is high when the bucket is near
        empty and falls as it fills, as the thesis describes; clipped to [0, 1]."""
        if isinstance(self.alpha_f, str):
            return min(1.0, max(0.0, 1.0 - fill_factor))
        return float(self.alpha_f)


# formation fields added after beds were first keyed; a bed's key names them only when set
OPTIONAL_FORMATION_EFFECTS = ("rolling_friction", "rolling_damping_ratio", "surface_energy")


@dataclass(frozen=True)
class BucketScenario:
    """A whole bucket-fill run: every part validated on construction."""

    run: RunSettings
    bucket: dict  # preset/file, mass and design overrides, as given
    formation: FormationSpec
    bin: BinSpec
    calibration_region_m: float
    drag: DragSpec
    source_dir: Path = field(default=Path("."), compare=False)

    def with_changes(self, **tables) -> BucketScenario:
        """A copy with some tables' fields changed, e.g. ``formation={"bulk_density_kg_per_m3":
        2000}``, ``run={"name": "x", "seed": 3}``, ``bucket={...}`` (merged)."""
        changed = {}
        for table, values in tables.items():
            current = getattr(self, table)
            if table == "bucket":
                changed[table] = {**current, **values}
            elif table == "calibration_region_m":
                changed[table] = float(values)
            else:
                changed[table] = replace(current, **values)
        return replace(self, **changed)

    def to_toml(self) -> str:
        """The scenario as a TOML document (what the run folder keeps as ``scenario.toml``)."""
        tables = {
            "run": asdict(self.run),
            "bucket": dict(self.bucket),
            "formation": asdict(self.formation),
            "bin": {**asdict(self.bin), "calibration_region_m": self.calibration_region_m},
            "drag": asdict(self.drag),
        }
        return "".join(f"[{name}]\n{_toml_table(values)}\n" for name, values in tables.items())

    def bed_key(self) -> dict:
        """What the bed depends on: formation, bin, seed, calibration (and bucket size)."""
        formation = asdict(self.formation)
        for name in OPTIONAL_FORMATION_EFFECTS:  # absent when off: keys of older beds hold
            if formation[name] == 0.0:
                del formation[name]
        return {
            "formation": formation,
            "bin": asdict(self.bin),
            "calibration_region_m": self.calibration_region_m,
            "seed": self.run.seed,
            "bucket": {k: v for k, v in self.bucket.items() if k != "mass_kg"},
        }


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise ConfigError(f"cannot write {value!r} to TOML")


def _toml_table(values: dict) -> str:
    return "".join(f"{k} = {_toml_value(v)}\n" for k, v in values.items() if v is not None)


def _checked(table: dict, cls, where: str, extra: set[str] = frozenset()) -> dict:
    """``table`` if its keys are ``cls``'s fields (or ``extra``) and its number fields hold
    numbers; else a ConfigError naming the key."""
    if not isinstance(table, dict):
        raise ConfigError(f"[{where}] must be a table")
    allowed = {f.name for f in fields(cls)} | set(extra)
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(f"[{where}]: unknown keys {unknown}; valid: {sorted(allowed)}")
    numeric = {f.name for f in fields(cls) if f.type in ("float", "int")}
    for key in sorted(numeric & set(table)):
        if not _is_number(table[key]):
            raise ConfigError(f"[{where}] {key} must be a finite number, got {table[key]!r}")
    return table


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


# [formation] contact parameters: each a physical bound, checked before the contact model is
# built so that the message names the key as the scenario spells it
FORMATION_BOUNDS = {
    "effective_modulus_pa": ("must be positive (E*, Pa)", lambda v: v > 0),
    "stiffness_ratio": ("must be positive (k* = k_n/k_s)", lambda v: v > 0),
    "friction": ("must be >= 0 (ball-ball mu)", lambda v: v >= 0),
    "bucket_friction": ("must be >= 0 (soil-metal mu_sm)", lambda v: v >= 0),
    "rolling_friction": ("must be >= 0", lambda v: v >= 0),
    "surface_energy": ("must be >= 0 (J/m^2)", lambda v: v >= 0),
    "normal_damping_ratio": ("must lie in [0, 1)", lambda v: 0 <= v < 1),
    "shear_damping_ratio": ("must lie in [0, 1)", lambda v: 0 <= v < 1),
    "rolling_damping_ratio": ("must lie in [0, 1)", lambda v: 0 <= v < 1),
}


def _check_formation(table: dict, where: str) -> dict:
    for key, (requirement, ok) in FORMATION_BOUNDS.items():
        if key in table and not ok(table[key]):
            raise ConfigError(f"{where} [formation]: {key} {requirement}, got {table[key]!r}")
    return table


def parse_scenario(text: str, source_dir: Path = Path("."), where: str = "scenario"):
    """Parse and validate a bucket-fill scenario TOML document."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: not valid TOML: {err}") from err
    return scenario_from_tables(data, source_dir, where)


def merged_tables(base: dict, changes: dict) -> dict:
    """``base`` tables with ``changes`` laid over them key by key (one level deep)."""
    merged = {name: dict(values) for name, values in base.items()}
    for name, values in changes.items():
        merged.setdefault(name, {}).update(values)
    return merged


def scenario_from_tables(data: dict, source_dir: Path = Path("."), where: str = "scenario"):
    """Validate parsed TOML tables into a :class:`BucketScenario`."""
    unknown = sorted(set(data) - {"run", "bucket", "formation", "bin", "drag"})
    if unknown:
        raise ConfigError(f"{where}: unknown tables {unknown}")
    try:
        run = RunSettings(**_checked(data.get("run", {}), RunSettings, "run"))
    except ConfigError as err:
        raise ConfigError(f"{where}: {err}") from err
    if "formation" not in data or "bulk_density_kg_per_m3" not in data["formation"]:
        raise ConfigError(f"{where}: [formation] needs bulk_density_kg_per_m3 (kg/m^3)")
    formation_table = _check_formation(
        _checked(data["formation"], FormationSpec, "formation"), where
    )
    formation = FormationSpec(**formation_table)
    bin_table = dict(_checked(data.get("bin", {}), BinSpec, "bin", {"calibration_region_m"}))
    calibration_region_m = float(bin_table.pop("calibration_region_m", 1.0))
    if not calibration_region_m > 0:
        raise ConfigError("[bin] calibration_region_m must be positive")
    bin_spec = BinSpec(**bin_table)
    drag = DragSpec(**_checked(data.get("drag", {}), DragSpec, "drag"))
    bucket = dict(data.get("bucket", {"preset": "esco_mark_iv"}))
    _check_bucket(bucket, where)
    scenario = BucketScenario(
        run, bucket, formation, bin_spec, calibration_region_m, drag, source_dir
    )
    from dragline_sim.bucket.shapes import bucket_shape

    bucket_shape(scenario)  # builds (and so validates) the bucket
    return scenario


def _check_bucket(bucket: dict, where: str) -> None:
    from dragline_sim.bucket.geometry import BucketDesign

    design_keys = {f.name for f in fields(BucketDesign)}
    unknown = sorted(set(bucket) - BUCKET_KEYS - design_keys)
    if unknown:
        raise ConfigError(f"{where} [bucket]: unknown keys {unknown}")
    if ("preset" in bucket) == ("file" in bucket):
        raise ConfigError(f'{where} [bucket]: give preset = "esco_mark_iv" or file = "x.stl"')
    if "preset" in bucket and bucket["preset"] not in PRESETS:
        raise ConfigError(
            f"{where} [bucket]: unknown preset {bucket['preset']!r}; valid: {list(PRESETS)}"
        )
    if "file" in bucket and "rated_capacity_m3" not in bucket:
        raise ConfigError(f"{where} [bucket]: a bucket file needs rated_capacity_m3 (m^3)")
    if "capacity_m3" in bucket:
        clash = sorted({"file", "side_inclination_deg", "rated_capacity_m3"} & set(bucket))
        if clash:
            raise ConfigError(
                f"{where} [bucket]: capacity_m3 sets a preset's side inclination and rated "
                f"capacity; it cannot go with {clash}"
            )
        if not isinstance(bucket["capacity_m3"], int | float) or not bucket["capacity_m3"] > 0:
            raise ConfigError(f"{where} [bucket]: capacity_m3 must be a positive number (m^3)")
    for key in ("scale", "rated_capacity_m3", "mass_kg"):
        if key in bucket and not (_is_number(bucket[key]) and bucket[key] > 0):
            raise ConfigError(
                f"{where} [bucket]: {key} must be a positive number, got {bucket[key]!r}"
            )


def load_scenario(path: str | Path) -> BucketScenario:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f"cannot read scenario {path}: {err}") from err
    return parse_scenario(text, path.parent, str(path))
