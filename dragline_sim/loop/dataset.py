"""A measured dataset: conditions and observed outcomes, with units and provenance.

On disk a dataset is a folder with ``dataset.toml`` and a CSV table (docs/loop.md)::

    [dataset]
    name = "stereo_survey"
    description = "how the data were obtained (instrument, site, date, procedure)"
    data = "data.csv"              # the table, relative to this file
    metric = "rmse"                # or "mean_abs_pct" (the thesis's weighted % error)
    order = "time_s"               # optional: the column that orders the rows in time/distance

    [outcome]
    column = "range_m"
    unit = "m"

    [conditions]                   # every column the model reads, with its unit
    left_u_px = { unit = "px", description = "box centre column, left image" }

    [model]                        # which model should explain the data, and its settings
    name = "stereo_ranging"
    baseline_m = 20.0

Every table and key is checked: an unknown one (a misspelt ``metrc``, ``[modle]``) is an error
naming it, the file and the valid ones, as for DEM scenarios; the ``[model]`` keys a known
model reads are listed in :data:`MODEL_SETTINGS`.
"""

from __future__ import annotations

import csv
import difflib
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dragline_sim.errors import ConfigError
from dragline_sim.files import OutputNameError, check_output_name, write_csv_rows, write_text
from dragline_sim.loop.tool_force_model import MODEL_KEYS as TOOL_FORCE_KEYS

METRICS = ("rmse", "mean_abs_pct")
#: The fewest rows a dataset may have: one measured value gives a residual (no more).
MIN_ROWS = 1
#: The fewest rows on which the loop tries candidate effects: below this it reports the
#: baseline's residuals and "too few rows" (5 rows already cannot reach a one-sided
#: Wilcoxon p below 2^-5 = 0.031; docs/loop.md).
MIN_ROWS_FOR_EFFECTS = 5
#: The keys of each table of ``dataset.toml``, and of each ``[conditions]`` entry
TABLE_KEYS = {
    "dataset": ("name", "description", "data", "metric", "order"),
    "outcome": ("column", "unit", "description"),
    "conditions": None,  # any column name; each entry has COLUMN_KEYS
    "model": None,  # "name" and the model's own settings (MODEL_SETTINGS)
}
COLUMN_KEYS = ("unit", "description")
#: The [model] settings each known model reads (besides "name"); an unknown model's settings
#: are not checked here (the model's name is reported when the model is built).
MODEL_SETTINGS = {
    "stereo_ranging": ("baseline_m", "fx_px", "cx_px"),
    "newlands_payload": ("simulation_report",),
    "triaxial_friction": (
        "effective_modulus_pa", "friction", "stiffness_ratio", "pressures_pa", "particle_count",
        "seed", "rolling_grid", "friction_grid", "results",
    ),
    "dem_tool_force": tuple(k for k in TOOL_FORCE_KEYS if k != "name"),
}  # fmt: skip
# [model] settings with a physical bound, whichever model reads them: (requirement, test)
MODEL_BOUNDS = {
    "baseline_m": ("a positive length (m)", lambda v: v > 0),
    "fx_px": ("a positive focal length (px)", lambda v: v > 0),
    "effective_modulus_pa": ("a positive modulus (E*, Pa)", lambda v: v > 0),
    "stiffness_ratio": ("positive (k* = k_n/k_s)", lambda v: v > 0),
    "friction": (">= 0", lambda v: v >= 0),
    "particle_count": ("an integer >= 1", lambda v: isinstance(v, int) and v >= 1),
}


def rmse(prediction: np.ndarray, observed: np.ndarray) -> float:
    """Root-mean-square error, in the outcome's unit."""
    return float(np.sqrt(np.mean((np.asarray(prediction) - np.asarray(observed)) ** 2)))


def mean_abs_pct(prediction: np.ndarray, observed: np.ndarray) -> float:
    """mean |prediction - observed| / mean |observed|, in %: the thesis's "weighted % error"
    of Table 3.6 with the observations as the reference."""
    observed = np.asarray(observed, float)
    return float(
        100.0 * np.mean(np.abs(np.asarray(prediction) - observed)) / np.mean(np.abs(observed))
    )


METRIC_FUNCTIONS = {"rmse": rmse, "mean_abs_pct": mean_abs_pct}


@dataclass(frozen=True)
class Column:
    name: str
    unit: str
    description: str = ""


@dataclass(frozen=True)
class MeasuredDataset:
    """A table of conditions and one observed outcome, and how it was obtained."""

    name: str
    description: str
    model: str
    model_config: dict
    conditions: tuple[Column, ...]
    outcome: Column
    metric: str
    table: dict[str, np.ndarray] = field(repr=False)
    order: str | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        if self.metric not in METRICS:
            raise ConfigError(
                f"dataset {self.name}: metric must be one of {METRICS}, got {self.metric!r}"
            )
        columns = [c.name for c in self.conditions] + [self.outcome.name]
        missing = [c for c in columns if c not in self.table]
        if missing:
            raise ConfigError(
                f"dataset {self.name}: the table has no column(s) {missing}; it has "
                f"{sorted(self.table)}"
            )
        if self.order is not None and self.order not in self.table:
            raise ConfigError(
                f"dataset {self.name}: order column {self.order!r} is not in the table"
            )
        lengths = {len(v) for v in self.table.values()}
        if len(lengths) != 1:
            raise ConfigError(f"dataset {self.name}: columns of unequal length {sorted(lengths)}")
        for name in columns + ([self.order] if self.order else []):
            bad = ~np.isfinite(self.table[name])
            if np.any(bad):
                raise ConfigError(
                    f"dataset {self.name}: column {name!r} has {int(bad.sum())} missing or "
                    f"non-numeric value(s), first at row {int(np.argmax(bad)) + 1}"
                )

    def __len__(self) -> int:
        return len(self.observed)

    @property
    def observed(self) -> np.ndarray:
        return self.table[self.outcome.name]

    def condition_values(self) -> dict[str, np.ndarray]:
        return {c.name: self.table[c.name] for c in self.conditions}

    def variables(self) -> dict[str, np.ndarray]:
        """The columns residuals are examined against: every condition, and the order column."""
        out = self.condition_values()
        if self.order and self.order not in out:
            out[self.order] = self.table[self.order]
        return out

    def unit_of(self, name: str) -> str:
        for c in (*self.conditions, self.outcome):
            if c.name == name:
                return c.unit
        return ""

    def subset(self, index: np.ndarray) -> MeasuredDataset:
        return replace(self, table={k: v[index] for k, v in self.table.items()})

    def error(self, prediction: np.ndarray) -> float:
        """The dataset's declared metric of ``prediction`` against the observations."""
        return METRIC_FUNCTIONS[self.metric](prediction, self.observed)


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    try:
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as err:
        raise ConfigError(f"cannot read the dataset table {path}: {err}") from err
    if not rows:
        raise ConfigError(f"{path}: no data rows")
    table = {}
    for name in rows[0]:
        values = []
        for row in rows:
            text = (row.get(name) or "").strip()
            try:
                values.append(float(text))
            except ValueError:
                values.append(math.nan)
        table[name.strip()] = np.array(values)
    return table


def load_dataset(path: str | Path) -> MeasuredDataset:
    """Read a dataset folder (or its ``dataset.toml``); every problem is a ConfigError that
    names the file and the field."""
    path = Path(path)
    toml_path = path / "dataset.toml" if path.is_dir() else path
    try:
        spec = tomllib.loads(toml_path.read_text())
    except OSError as err:
        raise ConfigError(f"cannot read {toml_path}: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{toml_path}: not valid TOML: {err}") from err
    _check_keys(spec, TABLE_KEYS, "top-level tables", toml_path)
    for table in TABLE_KEYS:
        if table not in spec:
            raise ConfigError(f"{toml_path}: missing [{table}] table (see docs/loop.md)")
        if not isinstance(spec[table], dict):
            raise ConfigError(f"{toml_path}: [{table}] must be a table (see docs/loop.md)")
    for table, keys in TABLE_KEYS.items():
        if keys is not None:
            _check_keys(spec[table], keys, f"keys in [{table}]", toml_path)
    meta = spec["dataset"]
    for key in ("name", "description", "data"):
        if not meta.get(key):
            raise ConfigError(f"{toml_path}: [dataset] needs {key!r}")
    try:
        check_output_name(meta["name"], "[dataset] name")
    except OutputNameError as err:
        raise ConfigError(f"{toml_path}: {err}") from err
    model = dict(spec["model"])
    if "name" not in model:
        raise ConfigError(f"{toml_path}: [model] needs 'name'")
    _check_model_settings(model, toml_path)
    if str(model["name"]) in MODEL_SETTINGS:
        valid = ("name", *MODEL_SETTINGS[str(model["name"])])
        _check_keys(model, valid, f"keys in [model] for model {model['name']!r}", toml_path)
    outcome = spec["outcome"]
    if "column" not in outcome or "unit" not in outcome:
        raise ConfigError(f"{toml_path}: [outcome] needs 'column' and 'unit'")
    conditions = []
    for name, value in spec["conditions"].items():
        if not isinstance(value, dict) or "unit" not in value:
            raise ConfigError(
                f'{toml_path}: condition {name!r} needs a unit, e.g. {{ unit = "m" }}'
            )
        _check_keys(value, COLUMN_KEYS, f"keys in condition {name!r}", toml_path)
        conditions.append(Column(name, str(value["unit"]), str(value.get("description", ""))))
    table = _read_csv(toml_path.parent / meta["data"])
    dataset = MeasuredDataset(
        name=str(meta["name"]),
        description=str(meta["description"]),
        model=str(model.pop("name")),
        model_config=model,
        conditions=tuple(conditions),
        outcome=Column(
            str(outcome["column"]), str(outcome["unit"]), str(outcome.get("description", ""))
        ),
        metric=str(meta.get("metric", "rmse")),
        table=table,
        order=meta.get("order"),
        source=toml_path,
    )
    if len(dataset) < MIN_ROWS:
        raise ConfigError(f"{toml_path}: {len(dataset)} rows; the loop needs at least {MIN_ROWS}")
    return dataset


def _check_keys(table: dict, valid, what: str, toml_path: Path) -> None:
    """A ConfigError naming every unknown key of ``table`` (each with the closest valid key,
    where one is close), the file and the valid keys."""
    valid = sorted(valid)
    unknown = sorted(set(table) - set(valid))
    if not unknown:
        return
    named = []
    for key in unknown:
        close = difflib.get_close_matches(key, valid, n=1)
        named.append(f"{key!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
    raise ConfigError(f"{toml_path}: unknown {what}: {', '.join(named)}; valid: {valid}")


def _check_model_settings(model: dict, toml_path: Path) -> None:
    """Physically impossible [model] settings (a negative modulus, friction or baseline)."""
    for key, (requirement, ok) in MODEL_BOUNDS.items():
        if key not in model:
            continue
        value = model[key]
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and ok(value)):
            raise ConfigError(f"{toml_path}: [model] {key} must be {requirement}, got {value!r}")


def write_dataset(folder: str | Path, dataset: MeasuredDataset) -> Path:
    """Write ``dataset`` as a folder (dataset.toml + data.csv) that :func:`load_dataset` reads;
    each file appears whole (written beside and renamed), CSV lines end in ``\\n``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    columns = list(dataset.table)
    rows = zip(*(dataset.table[c] for c in columns), strict=True)
    write_csv_rows(folder / "data.csv", [columns, *([repr(float(v)) for v in row] for row in rows)])

    def q(text: str) -> str:
        return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"') + '"'

    lines = ["[dataset]", f"name = {q(dataset.name)}", f"description = {q(dataset.description)}"]
    lines += ['data = "data.csv"', f"metric = {q(dataset.metric)}"]
    if dataset.order:
        lines.append(f"order = {q(dataset.order)}")
    lines += [
        "",
        "[outcome]",
        f"column = {q(dataset.outcome.name)}",
        f"unit = {q(dataset.outcome.unit)}",
    ]
    lines += ["", "[conditions]"]
    for c in dataset.conditions:
        lines.append(f"{c.name} = {{ unit = {q(c.unit)}, description = {q(c.description)} }}")
    lines += ["", "[model]", f"name = {q(dataset.model)}"]
    for key, value in dataset.model_config.items():
        lines.append(f"{key} = {q(value) if isinstance(value, str) else repr(value)}")
    return write_text(folder / "dataset.toml", "\n".join(lines) + "\n")
