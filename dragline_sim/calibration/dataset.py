"""The calibration dataset: one row per virtual triaxial test, in SI units.

Columns (the virtual triaxial test writes them):

* targets, the DEM micro-parameters: ``effective_modulus`` (E*, Pa), ``friction`` (contact
  friction coefficient mu, 1), ``stiffness_ratio`` (k* = k_s / k_n, 1) and, beyond the thesis,
  ``rolling_friction`` (rolling-resistance coefficient mu_r, 1; optional: 0 where a file has no
  such column, as for tests run without rolling resistance);
* predictors, the measured macro-properties: ``youngs_modulus`` (E_ym, Pa), ``resilient_modulus``
  (E_rm, Pa), ``poisson_ratio`` (conventional positive nu, 1; the thesis writes v_pr = -nu) and
  ``friction_coefficient`` (mu_f, 1, eq. 3.26).

A CSV file holds a header row with these names (any order, extra columns ignored); lines that
start with ``#`` are comments.
"""

from __future__ import annotations

import csv
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from dragline_sim.calibration.errors import CalibrationDataError
from dragline_sim.files import atomic_path

__all__ = [
    "COLUMN_UNITS",
    "OPTIONAL_COLUMNS",
    "PREDICTORS",
    "TARGETS",
    "CalibrationDataset",
    "dataset_digest",
    "dataset_from_columns",
    "read_dataset_csv",
    "write_dataset_csv",
]

TARGETS = ("effective_modulus", "friction", "stiffness_ratio", "rolling_friction")
OPTIONAL_COLUMNS = {"rolling_friction": 0.0}  # column: its value where a file lacks it
PREDICTORS = ("youngs_modulus", "resilient_modulus", "poisson_ratio", "friction_coefficient")
COLUMN_UNITS = {
    "effective_modulus": "Pa",
    "friction": "1",
    "stiffness_ratio": "1",
    "rolling_friction": "1",
    "youngs_modulus": "Pa",
    "resilient_modulus": "Pa",
    "poisson_ratio": "1",
    "friction_coefficient": "1",
}


@dataclass(frozen=True)
class CalibrationDataset:
    """Triaxial-test results, each attribute a float64 array of shape (n,), SI units.

    Attributes:
        effective_modulus: E*, Pa.
        friction: contact friction coefficient mu.
        stiffness_ratio: k* = k_s / k_n.
        rolling_friction: mu_r, the rolling-resistance coefficient (0: none).
        youngs_modulus: E_ym, Pa (eq. 3.23).
        resilient_modulus: E_rm, Pa (eq. 3.24).
        poisson_ratio: nu > 0 (the thesis's v_pr = -nu, eq. 3.25).
        friction_coefficient: mu_f (eq. 3.26).
        source: where the rows came from (a path or a description), for the saved model.
    """

    effective_modulus: np.ndarray
    friction: np.ndarray
    stiffness_ratio: np.ndarray
    rolling_friction: np.ndarray
    youngs_modulus: np.ndarray
    resilient_modulus: np.ndarray
    poisson_ratio: np.ndarray
    friction_coefficient: np.ndarray
    source: str = ""

    @property
    def rows(self) -> int:
        return int(self.youngs_modulus.shape[0])

    def column(self, name: str) -> np.ndarray:
        if name not in COLUMN_UNITS:
            raise CalibrationDataError(f"no dataset column {name!r}; columns: {list(COLUMN_UNITS)}")
        return getattr(self, name)


def dataset_from_columns(columns: Mapping[str, ArrayLike], source: str = "") -> CalibrationDataset:
    """Check and pack named columns (SI units) into a :class:`CalibrationDataset`.

    Raises:
        CalibrationDataError: a column is missing, not 1-D, of another length, not finite, a
            modulus is not positive, nu >= 1 (the thesis's shear modulus diverges) or a friction
            value or k* is negative, or there are fewer than two rows.
    """
    length = next((np.size(columns[n]) for n in COLUMN_UNITS if n in columns), 0)
    columns = {
        **{n: np.full(length, value) for n, value in OPTIONAL_COLUMNS.items()},
        **columns,
    }
    missing = [name for name in COLUMN_UNITS if name not in columns]
    if missing:
        raise CalibrationDataError(
            f"dataset lacks columns {missing}; it needs {list(COLUMN_UNITS)} (SI units)"
        )
    arrays = {name: np.asarray(columns[name], dtype=np.float64) for name in COLUMN_UNITS}
    lengths = {name: a.shape for name, a in arrays.items()}
    if any(a.ndim != 1 for a in arrays.values()) or len(set(lengths.values())) != 1:
        raise CalibrationDataError(f"dataset columns must be 1-D of one length, got {lengths}")
    if arrays["youngs_modulus"].shape[0] < 2:
        raise CalibrationDataError("dataset needs at least two rows")
    for name, a in arrays.items():
        if not np.all(np.isfinite(a)):
            raise CalibrationDataError(
                f"column {name!r} has non-finite values at rows "
                f"{np.flatnonzero(~np.isfinite(a))[:10].tolist()}"
            )
    for name in ("effective_modulus", "youngs_modulus", "resilient_modulus"):
        _require(arrays[name] > 0, name, "must be positive (Pa)")
    for name in ("friction", "stiffness_ratio", "rolling_friction", "friction_coefficient"):
        _require(arrays[name] >= 0, name, "must not be negative")
    _require(arrays["poisson_ratio"] < 1, "poisson_ratio", "must be below 1 (positive nu)")
    return CalibrationDataset(**arrays, source=source)


def _require(ok: np.ndarray, name: str, what: str) -> None:
    if not np.all(ok):
        rows = np.flatnonzero(~ok)[:10].tolist()
        raise CalibrationDataError(f"column {name!r} {what}; bad rows {rows}")


def read_dataset_csv(path: str | Path) -> CalibrationDataset:
    """Read a dataset CSV (header row of column names, ``#`` comments). See module docstring."""
    path = Path(path)
    try:
        with path.open(newline="") as f:
            lines = [line for line in f if line.strip() and not line.lstrip().startswith("#")]
    except OSError as err:
        raise CalibrationDataError(f"cannot read dataset {path}: {err}") from err
    reader = csv.DictReader(lines)
    try:
        rows = list(reader)
        columns = {name: [float(row[name]) for row in rows] for name in reader.fieldnames or ()}
    except (TypeError, ValueError) as err:
        raise CalibrationDataError(f"dataset {path} has a non-numeric or short row: {err}") from err
    return dataset_from_columns(columns, source=str(path))


def write_dataset_csv(dataset: CalibrationDataset, path: str | Path) -> Path:
    """Write ``dataset`` as CSV with a units comment line; floats round-trip exactly. The
    folder is made if missing."""
    path = Path(path)
    names = list(COLUMN_UNITS)
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        f.write("# units: " + ", ".join(f"{n} [{u}]" for n, u in COLUMN_UNITS.items()) + "\n")
        writer = csv.writer(f)
        writer.writerow(names)
        for i in range(dataset.rows):
            writer.writerow([repr(float(dataset.column(n)[i])) for n in names])
    return path


def dataset_digest(dataset: CalibrationDataset) -> str:
    """SHA-256 of the dataset's values (columns in :data:`COLUMN_UNITS` order): its version."""
    h = hashlib.sha256()
    for name in COLUMN_UNITS:
        h.update(name.encode())
        h.update(np.ascontiguousarray(dataset.column(name), dtype="<f8").tobytes())
    return h.hexdigest()
