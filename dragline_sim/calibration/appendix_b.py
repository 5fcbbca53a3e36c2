"""The thesis's Appendix B ("Model predictions - XGBoost vs PolyReg") and a re-fit on it.

Appendix B prints, per row, a formation's properties (Young's modulus in GPa, Poisson's ratio in
the thesis's sign v_pr = -nu, the shear modulus of eq. 3.27 in GPa, the friction coefficient),
the PFC micro-parameters found for it (emod = E* in GPa, printed "10^9"; fric = mu) and the
thesis's own predictions of both by its polynomial and XGBoost models. The text holds 163 rows
(15 of them exact repeats), not 100; the ``fric PolyReg`` column repeats ``emod PolyReg`` in every
row. Its prediction columns give Table 5.1 to four decimals (:func:`thesis_prediction_scores`),
so they are the thesis's held-out test rows.

Appendix B has no resilient modulus, so its re-fit (:func:`evaluate_appendix_b`) uses the seven
features without E_rm (``FEATURE_NAMES_WITHOUT_RESILIENT``) and the printed shear modulus (the
thesis computed it from unrounded v_pr; recomputing from the two-decimal v_pr is off by up to
0.03 GPa near v_pr = -0.86). Otherwise the pipeline is the calibration model's: grouped 80/20
split (or grouped k-fold) and, inside, the cross-validated random search.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
from sklearn.model_selection import GroupKFold

from dragline_sim.calibration.calibrator import LN_CANDIDATES, RELATIVE_TARGETS
from dragline_sim.calibration.errors import CalibrationDataError
from dragline_sim.calibration.features import FeatureMatrix, thesis_features
from dragline_sim.calibration.models import (
    SearchSettings,
    TargetMetrics,
    duplicate_groups,
    fit_target,
    score,
    train_test_indices,
)
from dragline_sim.files import atomic_path

__all__ = [
    "APPENDIX_B_COLUMNS",
    "APPENDIX_B_CSV",
    "APPENDIX_B_TARGETS",
    "AppendixBEvaluation",
    "AppendixBTable",
    "appendix_b_features",
    "evaluate_appendix_b",
    "parse_appendix_b",
    "read_appendix_b_csv",
    "thesis_prediction_scores",
    "write_appendix_b_csv",
]

APPENDIX_B_CSV = Path(__file__).resolve().parent / "data" / "appendix_b.csv"
APPENDIX_B_COLUMNS = (
    "youngs_modulus_gpa",
    "poisson_ratio_thesis",
    "shear_modulus_gpa",
    "friction_coefficient",
    "emod_gpa",
    "fric",
    "emod_polyreg_gpa",
    "emod_xgboost_gpa",
    "fric_polyreg",
    "fric_xgboost",
)
# Calibration target -> (true column, thesis polynomial column, thesis XGBoost column).
APPENDIX_B_TARGETS = MappingProxyType(
    {
        "effective_modulus": ("emod_gpa", "emod_polyreg_gpa", "emod_xgboost_gpa"),
        "friction": ("fric", "fric_polyreg", "fric_xgboost"),
    }
)
_START, _END = "APPENDIX B", "APPENDIX C"
_CSV_HEADER = (
    "# Appendix B of the dragline thesis (2018): model predictions, XGBoost vs PolyReg.\n"
    "# Parsed from the thesis text by dragline_sim.calibration.appendix_b.parse_appendix_b;\n"
    "# thesis_line is the 1-based line of the row in dragline-thesis.txt. Values as printed.\n"
    "# Units: moduli and emod (E*) in GPa; poisson_ratio_thesis is v_pr = -nu (negative);\n"
    "# friction_coefficient (mu_f), fric (mu) dimensionless. fric_polyreg repeats\n"
    "# emod_polyreg_gpa in every row, as printed in the thesis.\n"
)


@dataclass(frozen=True)
class AppendixBTable:
    """Appendix B's rows: ``columns`` maps each :data:`APPENDIX_B_COLUMNS` name to shape (n,).

    ``thesis_lines`` holds each row's 1-based line in the thesis text; ``tokens`` the printed
    strings (row-major), so the CSV keeps the thesis's digits.
    """

    columns: Mapping[str, np.ndarray]
    thesis_lines: np.ndarray
    tokens: tuple[tuple[str, ...], ...]

    @property
    def rows(self) -> int:
        return int(self.thesis_lines.shape[0])

    def column(self, name: str) -> np.ndarray:
        if name not in self.columns:
            raise CalibrationDataError(f"no Appendix B column {name!r}: {APPENDIX_B_COLUMNS}")
        return self.columns[name]


@dataclass(frozen=True)
class AppendixBEvaluation:
    """Our regressors re-fitted on Appendix B.

    Attributes:
        scheme: ``"80/20 split"`` or ``"<k>-fold cross-validation"`` (grouped by duplicates).
        xgboost, polynomial: held-out (or pooled out-of-fold) scores per target, E* in GPa.
        actual, xgboost_predicted, polynomial_predicted: per target, the scored rows.
        hyper_parameters: per target, the tuned XGBoost parameters of each fit.
        xgboost_learns: per target, the scale (``"value"`` or ``"ln"``) of each fit, chosen as
            for our own dataset (:data:`.calibrator.RELATIVE_TARGETS`, ``LN_CANDIDATES``).
    """

    scheme: str
    xgboost: Mapping[str, TargetMetrics]
    polynomial: Mapping[str, TargetMetrics]
    actual: Mapping[str, np.ndarray]
    xgboost_predicted: Mapping[str, np.ndarray]
    polynomial_predicted: Mapping[str, np.ndarray]
    hyper_parameters: Mapping[str, tuple[Mapping[str, float], ...]]
    xgboost_learns: Mapping[str, tuple[str, ...]] = field(default_factory=dict)


def parse_appendix_b(text: str) -> AppendixBTable:
    """Rows of ten numbers between the ``APPENDIX B`` and ``APPENDIX C`` headings of the text.

    Headings, blank lines and page breaks in between are skipped.

    Raises:
        CalibrationDataError: a heading is missing, a numeric line has other than ten fields,
            or there is no row.
    """
    lines = text.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == _START)
        end = next(i for i in range(start + 1, len(lines)) if lines[i].strip() == _END)
    except StopIteration as err:
        raise CalibrationDataError(
            f"the thesis text has no {_START!r} ... {_END!r} headings on lines of their own"
        ) from err
    numbers, where, tokens = [], [], []
    for i in range(start + 1, end):
        fields = lines[i].split()
        values = _floats(fields)
        if values is None:
            continue
        if len(values) != len(APPENDIX_B_COLUMNS):
            raise CalibrationDataError(
                f"thesis line {i + 1} has {len(values)} numbers, Appendix B rows have "
                f"{len(APPENDIX_B_COLUMNS)}: {lines[i]!r}"
            )
        numbers.append(values)
        where.append(i + 1)
        tokens.append(tuple(fields))
    if not numbers:
        raise CalibrationDataError("no Appendix B rows between its headings")
    return _table(np.array(numbers), np.array(where), tuple(tokens))


def _floats(fields: list[str]) -> list[float] | None:
    if not fields:
        return None
    try:
        return [float(f) for f in fields]
    except ValueError:
        return None


def _table(values: np.ndarray, lines: np.ndarray, tokens: tuple) -> AppendixBTable:
    columns = {name: values[:, j].copy() for j, name in enumerate(APPENDIX_B_COLUMNS)}
    return AppendixBTable(MappingProxyType(columns), lines.astype(np.int64), tokens)


def write_appendix_b_csv(table: AppendixBTable, path: str | Path) -> Path:
    """Write the table as CSV: a ``#`` header (source, units), then the printed values."""
    path = Path(path)
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        f.write(_CSV_HEADER)
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(("thesis_line", *APPENDIX_B_COLUMNS))
        for line, row in zip(table.thesis_lines, table.tokens, strict=True):
            writer.writerow((int(line), *row))
    return path


def read_appendix_b_csv(path: str | Path = APPENDIX_B_CSV) -> AppendixBTable:
    """Read the table back (by default the copy shipped in ``calibration/data``)."""
    path = Path(path)
    try:
        with path.open(newline="") as f:
            rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    except OSError as err:
        raise CalibrationDataError(f"cannot read Appendix B table {path}: {err}") from err
    header, body = rows[0], rows[1:]
    if tuple(header) != ("thesis_line", *APPENDIX_B_COLUMNS) or not body:
        raise CalibrationDataError(f"{path} is not an Appendix B table (header {header})")
    try:
        values = np.array([[float(v) for v in r[1:]] for r in body])
        lines = np.array([int(r[0]) for r in body])
    except ValueError as err:
        raise CalibrationDataError(f"{path} has a non-numeric value: {err}") from err
    return _table(values, lines, tuple(tuple(r[1:]) for r in body))


def appendix_b_features(table: AppendixBTable) -> FeatureMatrix:
    """The seven features without E_rm, with Appendix B's printed shear modulus."""
    return thesis_features(
        table.column("youngs_modulus_gpa"),
        table.column("poisson_ratio_thesis"),
        table.column("friction_coefficient"),
        resilient_gpa=None,
        shear_gpa=table.column("shear_modulus_gpa"),
    )


def thesis_prediction_scores(table: AppendixBTable) -> dict[str, dict[str, TargetMetrics]]:
    """RMSE and R^2 of the thesis's printed predictions against the printed E* (GPa) and mu."""
    out: dict[str, dict[str, TargetMetrics]] = {"xgboost": {}, "polynomial": {}}
    for target, (true, poly, xgb) in APPENDIX_B_TARGETS.items():
        out["polynomial"][target] = score(table.column(true), table.column(poly))
        out["xgboost"][target] = score(table.column(true), table.column(xgb))
    return out


def evaluate_appendix_b(
    table: AppendixBTable, settings: SearchSettings | None = None, outer_folds: int | None = None
) -> AppendixBEvaluation:
    """Fit and score both regressors on Appendix B for E* (GPa) and mu.

    Args:
        table: the parsed appendix.
        settings: the search (thesis: 200 combinations, 10 folds) and split settings.
        outer_folds: ``None`` scores once on a grouped ``test_fraction`` hold-out (the thesis's
            80/20 split); an integer k scores every row once, out of fold, in a grouped k-fold
            cross-validation with the whole search repeated inside each fold.
    """
    settings = settings or SearchSettings()
    x = appendix_b_features(table).values
    truths = np.column_stack([table.column(true) for true, _, _ in APPENDIX_B_TARGETS.values()])
    groups = duplicate_groups(x, truths)  # here the same 148 groups as by features alone
    if outer_folds is None:
        splits = [train_test_indices(groups, settings.test_fraction, settings.seed)]
        scheme = f"{1 - settings.test_fraction:.0%}/{settings.test_fraction:.0%} split"
    else:
        folds = GroupKFold(n_splits=outer_folds, shuffle=True, random_state=settings.seed)
        splits = list(folds.split(x, groups=groups))
        scheme = f"{outer_folds}-fold cross-validation"
    metrics: dict[str, dict[str, TargetMetrics]] = {"xgboost": {}, "polynomial": {}}
    actual, xgb_pred, poly_pred, params, learns = {}, {}, {}, {}, {}
    for target, (true, _, _) in APPENDIX_B_TARGETS.items():
        y = table.column(true)
        pipeline = {  # the same as our own dataset's
            "choose_scale": target in LN_CANDIDATES,
            "score_on_ln": target in RELATIVE_TARGETS,
        }
        fits = [
            fit_target(x, y, train, test, settings, groups, label=target, **pipeline)
            for train, test in splits
        ]
        actual[target] = np.concatenate([f.actual for f in fits])
        xgb_pred[target] = np.concatenate([f.xgboost_predicted for f in fits])
        poly_pred[target] = np.concatenate([f.polynomial_predicted for f in fits])
        metrics["xgboost"][target] = score(actual[target], xgb_pred[target])
        metrics["polynomial"][target] = score(actual[target], poly_pred[target])
        params[target] = tuple(MappingProxyType(dict(f.xgboost.params)) for f in fits)
        learns[target] = tuple("ln" if f.xgboost.log_target else "value" for f in fits)
    return AppendixBEvaluation(
        scheme,
        metrics["xgboost"],
        metrics["polynomial"],
        actual,
        xgb_pred,
        poly_pred,
        params,
        MappingProxyType(learns),
    )
