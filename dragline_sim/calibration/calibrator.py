"""The trained calibration model: properties in, DEM micro-parameters out; saved and loaded.

:func:`train_calibration_model` builds the ten thesis features of a triaxial dataset, holds out
20 % of the rows and fits, per target (E*, mu and, beyond the thesis, which fixed k* = 1, k*),
the tuned XGBoost regressor and the polynomial baseline (:mod:`.models`). E* is in GPa, as in
the thesis; predictions come back in Pa. The polynomial baseline stays eq. 3.30 on the value.

Beyond the thesis, the scale each XGBoost learns and is searched on:

- E* (:data:`RELATIVE_TARGETS`) is learnt as ln(E*) and its search is scored by the RMSE of
  ln, a relative error. The sweep samples E* log-uniformly over three decades, and trees
  fitted to the value spend their splits where the squared error is large, at the stiff end,
  so a soft formation got too stiff an E*. The Rangal round trip showed it (its E_ym came out
  16.3 % too stiff and E_sm 28.8 %, beyond Table 3.4's 8.21 and 4.46 %); scored on ln, the
  held-out RMSE of ln E* fell from 0.38 to 0.13 (on tests with E_ym below 1 GPa from 0.47 to
  0.11) while its RMSE on the value rose from 2.3 to 2.7 GPa (the polynomial's: 3.5;
  ``bench/calibration_relative_error.py``). A formation's
  calibration is judged in percent (Table 3.4), so this is the error that matters.
- mu (:data:`LN_CANDIDATES`) is searched on the value and on ln, each scored on the value,
  and the lower mean CV RMSE on the training rows wins. Its relative error is no guide: above
  mu of about one the properties hardly change (sliding gives way to rolling), and scored on
  ln its held-out RMSE rose above the polynomial's (17.4 against 16.2).

A saved model is a folder: one XGBoost JSON file per target (``<target>.xgboost.json``) and
``calibration_model.json`` with the feature names and units, the target units, the polynomial
weights, the hyper-parameters, the held-out metrics, the dataset's size and SHA-256 and the code
version. :func:`load_calibration_model` reads it back for the CLI.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import sklearn
import xgboost
from numpy.typing import ArrayLike
from xgboost import XGBRegressor

from dragline_sim.calibration.dataset import (
    COLUMN_UNITS,
    TARGETS,
    CalibrationDataset,
    dataset_digest,
)
from dragline_sim.calibration.errors import CalibrationDataError, CalibrationModelFileError
from dragline_sim.calibration.features import (
    FEATURE_NAMES,
    FEATURE_NAMES_WITHOUT_RESILIENT,
    FEATURE_UNITS,
    PA_PER_GPA,
    FeatureMatrix,
    dataset_features,
    features_from_si,
)
from dragline_sim.calibration.models import (
    PolynomialModel,
    SearchSettings,
    TargetFit,
    TargetMetrics,
    duplicate_groups,
    fit_target,
    train_test_indices,
)
from dragline_sim.files import atomic_path, write_json

__all__ = [
    "MODEL_FILE",
    "PROPERTY_BOUNDS",
    "TARGET_MODEL_UNITS",
    "CalibrationModel",
    "CalibrationTraining",
    "LN_CANDIDATES",
    "RELATIVE_TARGETS",
    "check_properties",
    "code_version",
    "held_out_split",
    "load_calibration_model",
    "save_calibration_model",
    "train_calibration_model",
]

MODEL_FILE = "calibration_model.json"
FORMAT = "dragline-calibration-model"
FORMAT_VERSION = 1
# Unit each target is learnt in, and the factor that takes it to SI.
TARGET_MODEL_UNITS = MappingProxyType(
    {
        "effective_modulus": ("GPa", PA_PER_GPA),
        "friction": ("1", 1.0),
        "stiffness_ratio": ("1", 1.0),
        "rolling_friction": ("1", 1.0),
    }
)
#: targets whose XGBoost learns ln(value) and is searched for the lowest RMSE of ln, a
#: relative error (models.fit_target's score_on_ln; module docstring)
RELATIVE_TARGETS = frozenset({"effective_modulus"})
#: targets whose XGBoost is searched on the value and on ln(value); the lower mean
#: cross-validated RMSE, scored on the value, wins (models.fit_target's choose_scale)
LN_CANDIDATES = frozenset({"friction"})
_PROPERTIES = ("youngs_modulus", "resilient_modulus", "poisson_ratio", "friction_coefficient")
_RATIO = "resilient_modulus / youngs_modulus"
#: what a formation's measured property must satisfy to be physical: (requirement, test)
PROPERTY_BOUNDS = MappingProxyType(
    {
        "youngs_modulus": ("a positive modulus (Pa)", lambda v: v > 0),
        "resilient_modulus": ("a positive modulus (Pa)", lambda v: v > 0),
        "poisson_ratio": (
            "in (-1, 0.5) (an isotropic solid's range; positive nu, thesis v_pr = -nu)",
            lambda v: -1.0 < v < 0.5,
        ),
        "friction_coefficient": (">= 0 (mu_f, eq. 3.26)", lambda v: v >= 0),
    }
)


def check_properties(properties: Mapping[str, ArrayLike], spell=lambda name: name) -> None:
    """Raise CalibrationDataError naming the first property (as ``spell(name)`` writes it, e.g.
    a CLI flag) that is not finite or not physical (:data:`PROPERTY_BOUNDS`); absent ones pass."""
    for name, (requirement, ok) in PROPERTY_BOUNDS.items():
        if name not in properties or properties[name] is None:
            continue
        values = np.atleast_1d(np.asarray(properties[name], dtype=np.float64))
        bad = ~(np.isfinite(values) & ok(values))
        if np.any(bad):
            value = values[int(np.argmax(bad))]
            raise CalibrationDataError(f"{spell(name)} must be {requirement}, got {value:.6g}")


@dataclass(frozen=True)
class CalibrationModel:
    """Predicts E* (Pa), mu, k* and mu_r from formation properties (SI, positive nu).

    Attributes:
        feature_names: the columns the regressors take (:mod:`.features`).
        xgboost: the fitted trees per target, in its model unit (:data:`TARGET_MODEL_UNITS`);
            for a target in ``log_targets`` they predict its logarithm.
        polynomial: the baseline per target, same units.
        metadata: what ``calibration_model.json`` records (metrics, parameters, versions).
        fixed: targets that did not vary in the training data (SI), e.g. k* = 1 as the thesis
            fixed it or mu_r = 0 for tests without rolling resistance: predicted as that value.
        log_targets: targets whose trees learnt ln(target in its model unit).
    """

    feature_names: tuple[str, ...]
    xgboost: Mapping[str, XGBRegressor]
    polynomial: Mapping[str, PolynomialModel]
    metadata: Mapping[str, Any]
    fixed: Mapping[str, float] = field(default_factory=dict)
    log_targets: frozenset[str] = frozenset()

    @property
    def targets(self) -> tuple[str, ...]:
        return (*self.xgboost, *self.fixed)

    def features(self, properties: Mapping[str, ArrayLike]) -> FeatureMatrix:
        """The feature matrix of ``properties`` (keys ``youngs_modulus`` [Pa],
        ``resilient_modulus`` [Pa], ``poisson_ratio`` [positive nu], ``friction_coefficient``)."""
        needed = [p for p in _PROPERTIES if p != "resilient_modulus" or self._uses_resilient]
        missing = [p for p in needed if p not in properties]
        if missing:
            raise CalibrationDataError(f"properties lack {missing}; give {needed} in SI units")
        matrix = features_from_si(
            properties["youngs_modulus"],
            properties["poisson_ratio"],
            properties["friction_coefficient"],
            resilient_modulus=properties["resilient_modulus"] if self._uses_resilient else None,
        )
        if matrix.names != self.feature_names:
            raise CalibrationModelFileError(
                f"model features {self.feature_names} differ from this code's {matrix.names}"
            )
        return matrix

    def predict(self, properties: Mapping[str, ArrayLike]) -> dict[str, float | np.ndarray]:
        """XGBoost predictions ``{effective_modulus [Pa], friction, stiffness_ratio,
        rolling_friction}`` (fixed targets: their training value).

        Scalars in give floats out; arrays of shape (n,) give arrays of shape (n,).
        """
        return self._predict(
            properties,
            {
                t: (lambda x, m=m: np.exp(m.predict(x))) if t in self.log_targets else m.predict
                for t, m in self.xgboost.items()
            },
        )

    def outside_training(self, properties: Mapping[str, float]) -> list[str]:
        """Why ``properties`` (one formation, SI) lie outside the training rows, one sentence
        per property (and for E_rm / E_ym) beyond the range the model saw; empty if none or
        if the model file predates the record. Trees do not extrapolate: beyond the data a
        prediction is that of the nearest edge."""
        ranges = self.metadata.get("training_ranges", {})
        values = {name: properties.get(name) for name in _PROPERTIES}
        if values["resilient_modulus"] is not None and values["youngs_modulus"]:
            values[_RATIO] = values["resilient_modulus"] / values["youngs_modulus"]
        out = []
        for name, (low, high) in ranges.items():
            value = values.get(name)
            if value is not None and not low <= value <= high:
                out.append(
                    f"{name} = {value:.4g} is outside the training data's {low:.4g} to {high:.4g}"
                )
        return out

    def predict_polynomial(self, properties: Mapping[str, ArrayLike]) -> dict[str, Any]:
        """The polynomial baseline's predictions, as :meth:`predict`."""
        return self._predict(properties, {t: m.predict for t, m in self.polynomial.items()})

    @property
    def _uses_resilient(self) -> bool:
        return "res_modulus_gpa" in self.feature_names

    def _predict(self, properties: Mapping[str, ArrayLike], predictors: dict) -> dict[str, Any]:
        x = self.features(properties).values
        scalar = all(np.ndim(properties[p]) == 0 for p in _PROPERTIES if p in properties)
        out: dict[str, Any] = {}
        for target, predict in predictors.items():
            values = np.asarray(predict(x), dtype=np.float64) * TARGET_MODEL_UNITS[target][1]
            out[target] = float(values[0]) if scalar else values
        for target, value in self.fixed.items():
            out[target] = float(value) if scalar else np.full(x.shape[0], float(value))
        return out


@dataclass(frozen=True)
class CalibrationTraining:
    """A trained model with what its evaluation plots need.

    Attributes:
        model: the calibration model.
        features: the dataset's feature matrix, shape (n, 10).
        targets: each target in its model unit, shape (n,).
        train_index, test_index: the 80/20 split of the rows.
        groups: per row, the group that stays on one side of every split and fold
            (:func:`~dragline_sim.calibration.models.duplicate_groups`), shape (n,).
        fits: per target, both regressors and their held-out predictions (model units).
        settings: the search settings used.
    """

    model: CalibrationModel
    features: FeatureMatrix
    targets: Mapping[str, np.ndarray]
    train_index: np.ndarray
    test_index: np.ndarray
    fits: Mapping[str, TargetFit]
    settings: SearchSettings
    groups: np.ndarray


def train_calibration_model(
    dataset: CalibrationDataset,
    settings: SearchSettings | None = None,
    code: str | None = None,
    checkpoint: str | Path | None = None,
    progress: bool = False,
    provenance: Mapping[str, Any] | None = None,
) -> CalibrationTraining:
    """Fit and evaluate the calibration model on a triaxial dataset (see module docstring).

    Args:
        dataset: the triaxial results, SI units.
        settings: search and split settings; the thesis's by default (200 x 10-fold, 80/20).
        code: code version to record; :func:`code_version` by default.
        checkpoint: folder of the resumable search records, one per target
            (:func:`.models.tune_xgboost`); ``None`` keeps none.
        progress: a progress bar per target's search.
        provenance: how the dataset was made (``dataset``'s JSON beside the CSV: results file,
            points, tests, the selection of tests), recorded with the model as given.
    """
    settings = settings or SearchSettings()
    matrix, groups, train, test = held_out_split(dataset, settings)
    fixed = {  # constant over the training rows: nothing to learn
        t: float(dataset.column(t)[train][0])
        for t in TARGETS
        if np.ptp(dataset.column(t)[train]) == 0
    }
    targets = {t: dataset.column(t) / TARGET_MODEL_UNITS[t][1] for t in TARGETS if t not in fixed}
    search = {"checkpoint": checkpoint, "progress": progress}
    fits = {
        t: fit_target(
            matrix.values,
            y,
            train,
            test,
            settings,
            groups,
            choose_scale=t in LN_CANDIDATES,
            score_on_ln=t in RELATIVE_TARGETS,
            **search,
            label=t,
        )
        for t, y in targets.items()
    }
    meta = {
        "feature_units": {n: FEATURE_UNITS[n] for n in matrix.names},
        "property_units": {p: COLUMN_UNITS[p] for p in _PROPERTIES},
        "dataset": {
            "rows": dataset.rows,
            "sha256": dataset_digest(dataset),
            "source": dataset.source,
            "train_rows": int(len(train)),
            "test_rows": int(len(test)),
            **({"provenance": dict(provenance)} if provenance else {}),
        },
        "search": {
            "n_iter": settings.n_iter,
            "cv_folds": settings.cv_folds,
            "test_fraction": settings.test_fraction,
            "seed": settings.seed,
            "ranges": {k: list(v) for k, v in settings.ranges.items()},
        },
        "targets": {t: _target_record(t, fit) for t, fit in fits.items()},
        "fixed_targets": fixed,
        "training_ranges": _training_ranges(dataset, train, "res_modulus_gpa" in matrix.names),
        **_versions(code),
    }
    model = CalibrationModel(
        feature_names=matrix.names,
        xgboost={t: fit.xgboost.regressor for t, fit in fits.items()},
        polynomial={t: fit.polynomial for t, fit in fits.items()},
        metadata=meta,
        fixed=MappingProxyType(fixed),
        log_targets=frozenset(t for t, fit in fits.items() if fit.xgboost.log_target),
    )
    return CalibrationTraining(model, matrix, targets, train, test, fits, settings, groups)


def held_out_split(
    dataset: CalibrationDataset, settings: SearchSettings | None = None
) -> tuple[FeatureMatrix, np.ndarray, np.ndarray, np.ndarray]:
    """The dataset's feature matrix, its row groups and the (train, test) row indices that
    :func:`train_calibration_model` uses: a triaxial point's three tests share their
    micro-parameters, so they form one group and stay on one side of the split."""
    settings = settings or SearchSettings()
    matrix = dataset_features(dataset)
    groups = duplicate_groups(matrix.values, np.column_stack([dataset.column(t) for t in TARGETS]))
    train, test = train_test_indices(groups, settings.test_fraction, settings.seed)
    return matrix, groups, train, test


def _training_ranges(dataset: CalibrationDataset, rows: np.ndarray, resilient: bool) -> dict:
    """[min, max] of each property (SI) and of E_rm / E_ym over the training rows."""
    columns = {
        p: dataset.column(p)[rows] for p in _PROPERTIES if resilient or p != "resilient_modulus"
    }
    if resilient:
        columns[_RATIO] = columns["resilient_modulus"] / columns["youngs_modulus"]
    return {name: [float(v.min()), float(v.max())] for name, v in columns.items()}


def _metrics_record(m: TargetMetrics, scale: float) -> dict[str, float | None]:
    return {"rmse": m.rmse * scale, "r2": None if math.isnan(m.r2) else m.r2, "n": m.n}


def _target_record(target: str, fit: TargetFit) -> dict[str, Any]:
    unit, scale = TARGET_MODEL_UNITS[target]
    return {
        "unit": COLUMN_UNITS[target],
        "model_unit": unit,
        "model_unit_to_si": scale,
        "xgboost_file": f"{target}.xgboost.json",
        "xgboost_learns": "ln" if fit.xgboost.log_target else "value",
        "hyper_parameters": dict(fit.xgboost.params),
        **(
            {"cv_scored_on": "ln", "cv_rmse_ln": fit.xgboost.cv_rmse}
            if fit.xgboost.scored_on_ln
            else {"cv_rmse": fit.xgboost.cv_rmse * scale}
        ),
        **(
            {"cv_rmse_by_scale": {k: v * scale for k, v in fit.xgboost.cv_rmse_by_scale.items()}}
            if fit.xgboost.cv_rmse_by_scale
            else {}
        ),
        "polynomial": {
            "intercept": fit.polynomial.intercept,
            "coefficients": list(fit.polynomial.coefficients),
        },
        "test": {
            "xgboost": _metrics_record(fit.xgboost_metrics, scale),
            "polynomial": _metrics_record(fit.polynomial_metrics, scale),
        },
    }


def code_version() -> str:
    """``<package version>+g<commit>`` from the install metadata and the checkout's git HEAD."""
    try:
        version = importlib_metadata.version("dragline_perception")
    except importlib_metadata.PackageNotFoundError:
        version = "unknown"
    commit = _git_head(Path(__file__).resolve())
    return f"{version}+g{commit[:12]}" if commit else version


def _git_head(start: Path) -> str | None:
    """The commit of the git checkout above ``start``, read from its files (no git process)."""
    for folder in start.parents:
        head = folder / ".git" / "HEAD"
        if not head.is_file():
            continue
        text = head.read_text().strip()
        if not text.startswith("ref: "):
            return text
        ref = text[5:]
        ref_file = folder / ".git" / ref
        if ref_file.is_file():
            return ref_file.read_text().strip()
        packed = folder / ".git" / "packed-refs"
        if packed.is_file():
            for line in packed.read_text().splitlines():
                if line.endswith(" " + ref):
                    return line.split()[0]
        return None
    return None


def _versions(code: str | None) -> dict[str, str]:
    return {
        "code_version": code if code is not None else code_version(),
        "xgboost_version": xgboost.__version__,
        "sklearn_version": sklearn.__version__,
    }


def save_calibration_model(model: CalibrationModel, folder: str | Path) -> Path:
    """Write ``model`` into ``folder`` (created); returns the ``calibration_model.json`` path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    record = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "feature_names": list(model.feature_names),
        **{k: v for k, v in model.metadata.items() if k not in ("format", "format_version")},
        "fixed_targets": dict(model.fixed),
    }
    targets = dict(record.get("targets", {}))
    for target, regressor in model.xgboost.items():
        poly = model.polynomial[target]
        entry = dict(targets.get(target, {}))
        entry |= {
            "unit": COLUMN_UNITS[target],
            "model_unit": TARGET_MODEL_UNITS[target][0],
            "model_unit_to_si": TARGET_MODEL_UNITS[target][1],
            "xgboost_file": f"{target}.xgboost.json",
            "xgboost_learns": "ln" if target in model.log_targets else "value",
            "polynomial": {"intercept": poly.intercept, "coefficients": list(poly.coefficients)},
        }
        with atomic_path(folder / entry["xgboost_file"]) as tmp:
            regressor.save_model(tmp)
        targets[target] = entry
    record["targets"] = targets
    path = folder / MODEL_FILE
    write_json(path, record, indent=2, sort_keys=False)
    return path


def load_calibration_model(folder: str | Path) -> CalibrationModel:
    """Read a model written by :func:`save_calibration_model`.

    Raises:
        CalibrationModelFileError: the folder lacks ``calibration_model.json`` or a regressor
            file, the JSON is malformed, or it is of another format or feature set.
    """
    folder = Path(folder)
    path = folder / MODEL_FILE
    try:
        record = json.loads(path.read_text())
    except OSError as err:
        raise CalibrationModelFileError(
            f"no calibration model at {folder}: {path.name} cannot be read ({err})"
        ) from err
    except json.JSONDecodeError as err:
        raise CalibrationModelFileError(f"{path} is not valid JSON: {err}") from err
    if record.get("format") != FORMAT or record.get("format_version") != FORMAT_VERSION:
        raise CalibrationModelFileError(
            f"{path} is not a {FORMAT} v{FORMAT_VERSION} file (format "
            f"{record.get('format')!r} v{record.get('format_version')!r})"
        )
    names = tuple(record.get("feature_names", ()))
    if names not in (FEATURE_NAMES, FEATURE_NAMES_WITHOUT_RESILIENT):
        raise CalibrationModelFileError(f"{path} has unknown feature names {names}")
    xgb_models, polynomials, log_targets = {}, {}, set()
    for target, entry in record.get("targets", {}).items():
        if target not in TARGET_MODEL_UNITS:
            raise CalibrationModelFileError(f"{path} has an unknown target {target!r}")
        try:
            regressor = XGBRegressor()
            regressor.load_model(folder / entry["xgboost_file"])
            learns = entry.get("xgboost_learns", "value")  # older files: the value
            if learns not in ("ln", "value"):
                raise ValueError(f"xgboost_learns must be 'ln' or 'value', got {learns!r}")
            if learns == "ln":
                log_targets.add(target)
            poly = entry["polynomial"]
            polynomials[target] = PolynomialModel(
                float(poly["intercept"]), tuple(float(c) for c in poly["coefficients"])
            )
        except (KeyError, TypeError, ValueError, xgboost.core.XGBoostError) as err:
            raise CalibrationModelFileError(
                f"{path}: target {target!r} cannot be loaded ({err}); re-save the model"
            ) from err
        xgb_models[target] = regressor
    if not xgb_models:
        raise CalibrationModelFileError(f"{path} lists no targets")
    try:
        fixed = {str(t): float(v) for t, v in record.get("fixed_targets", {}).items()}
    except (AttributeError, TypeError, ValueError) as err:
        raise CalibrationModelFileError(f"{path}: fixed_targets is malformed ({err})") from err
    unknown = sorted(set(fixed) - set(TARGET_MODEL_UNITS))
    if unknown:
        raise CalibrationModelFileError(f"{path} has unknown fixed targets {unknown}")
    meta = {k: v for k, v in record.items() if k != "feature_names"}
    return CalibrationModel(
        names, xgb_models, polynomials, meta, MappingProxyType(fixed), frozenset(log_targets)
    )
