"""The calibration report: ``figures.json``, a Markdown page beside Table 5.1, and PNG plots.

:func:`calibration_figures` gathers the numbers (SI: E* RMSE in Pa; R^2 ``None`` where the target
is constant), :func:`calibration_markdown` writes the tables (E* in GPa, as the thesis), and
:func:`write_calibration_report` writes all of it into a folder.

``figures.json`` keys: ``units``; from a trained model ``dataset_rows``, ``train_rows``,
``test_rows``, ``dataset_sha256``, ``dataset_provenance`` (where ``dataset`` wrote it beside
the CSV: results file, points, tests, selection), ``code_version``, ``hyper_parameters``,
``xgboost_learns``
(target -> ``"ln"`` or ``"value"``, the scale its trees learnt), ``xgboost_scored_on_ln`` (the
targets whose search scored the RMSE of ln), ``xgboost_cv_rmse_by_scale``
(target -> scale -> the best mean CV RMSE, SI, where both scales were searched) and ``xgboost`` /
``polynomial`` (target -> ``{"rmse", "r2"}`` on the held-out rows); from an Appendix B re-fit
``appendix_b`` (``rows``, ``unique_rows``, ``scheme``, ``xgboost_learns`` (target -> the scale
of each fit), ``xgboost``, ``polynomial`` and
``thesis_printed_predictions``); always ``thesis_table_5_1``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dragline_sim.calibration.appendix_b import (
    AppendixBEvaluation,
    AppendixBTable,
    appendix_b_features,
    thesis_prediction_scores,
)
from dragline_sim.calibration.calibrator import (
    RELATIVE_TARGETS,
    TARGET_MODEL_UNITS,
    CalibrationTraining,
)
from dragline_sim.calibration.dataset import COLUMN_UNITS, TARGETS
from dragline_sim.calibration.evaluation import (
    cumulative_gains,
    learning_curve_rmse,
    partial_dependence_curve,
)
from dragline_sim.calibration.features import FeatureMatrix
from dragline_sim.calibration.models import TargetMetrics, duplicate_groups
from dragline_sim.calibration.plots import (
    plot_cumulative_gains,
    plot_learning_curve,
    plot_partial_dependence,
    plot_predicted_vs_actual,
)
from dragline_sim.calibration.reference import TABLE_5_1
from dragline_sim.files import write_text
from dragline_sim.symbols import THESIS_SYMBOLS

__all__ = [
    "PDP_FEATURES",
    "calibration_figures",
    "calibration_markdown",
    "write_calibration_report",
]

MODELS = ("xgboost", "polynomial")
_MODEL_TITLES = {"xgboost": "XGBoost", "polynomial": "Polynomial regression"}
_LABELS = {
    "effective_modulus": "E* (GPa)",
    "friction": "mu",
    "stiffness_ratio": "k*",
    "rolling_friction": "mu_r",
}
_SYMBOLS = {name: symbol for symbol, name in THESIS_SYMBOLS.items()}
# Figures 5.9-5.12: the property whose partial dependence each shows.
PDP_FEATURES = {
    "fric_coeff": "mu_f",
    "psn_ratio": "v_pr (= -nu)",
    "yng_modulus_gpa": "E_ym (GPa)",
    "shear_modulus_gpa": "E_sm (GPa)",
}


def _record(m: TargetMetrics | Mapping[str, float], target: str) -> dict[str, float | None]:
    """``{"rmse": SI, "r2": float | None}`` from model-unit metrics."""
    rmse, r2 = (m.rmse, m.r2) if isinstance(m, TargetMetrics) else (m["rmse"], m["r2"])
    return {
        "rmse": float(rmse) * TARGET_MODEL_UNITS[target][1],
        "r2": None if math.isnan(r2) else float(r2),
    }


def _by_model(metrics: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    return {m: {t: _record(v, t) for t, v in metrics[m].items()} for m in MODELS}


def calibration_figures(
    training: CalibrationTraining | None = None,
    appendix: AppendixBEvaluation | None = None,
    appendix_table: AppendixBTable | None = None,
) -> dict[str, Any]:
    """The report's numbers as a JSON-ready dict (see module docstring)."""
    figures: dict[str, Any] = {"units": {t: COLUMN_UNITS[t] for t in TARGETS}}
    if training is not None:
        meta = training.model.metadata
        figures |= {
            "dataset_rows": int(training.features.values.shape[0]),
            "train_rows": int(len(training.train_index)),
            "test_rows": int(len(training.test_index)),
            "dataset_sha256": meta["dataset"]["sha256"],
            **(
                {"dataset_provenance": meta["dataset"]["provenance"]}
                if "provenance" in meta["dataset"]
                else {}
            ),
            "code_version": meta["code_version"],
            "hyper_parameters": {t: dict(f.xgboost.params) for t, f in training.fits.items()},
            "xgboost_learns": {
                t: "ln" if f.xgboost.log_target else "value" for t, f in training.fits.items()
            },
            "xgboost_scored_on_ln": sorted(
                t for t, f in training.fits.items() if f.xgboost.scored_on_ln
            ),
            "xgboost_cv_rmse_by_scale": {
                t: {k: v * TARGET_MODEL_UNITS[t][1] for k, v in f.xgboost.cv_rmse_by_scale.items()}
                for t, f in training.fits.items()
                if f.xgboost.cv_rmse_by_scale
            },
            "fixed_targets": dict(training.model.fixed),
            **_by_model(
                {
                    "xgboost": {t: f.xgboost_metrics for t, f in training.fits.items()},
                    "polynomial": {t: f.polynomial_metrics for t, f in training.fits.items()},
                }
            ),
        }
    if appendix is not None:
        section: dict[str, Any] = {
            "scheme": appendix.scheme,
            "xgboost_learns": {t: list(v) for t, v in appendix.xgboost_learns.items()},
        }
        if appendix_table is not None:
            x = appendix_b_features(appendix_table).values
            section |= {
                "rows": appendix_table.rows,
                "unique_rows": int(duplicate_groups(x).max() + 1),
                "thesis_printed_predictions": _by_model(thesis_prediction_scores(appendix_table)),
            }
        section |= _by_model({"xgboost": appendix.xgboost, "polynomial": appendix.polynomial})
        figures["appendix_b"] = section
    figures["thesis_table_5_1"] = _by_model(TABLE_5_1)
    return figures


def _cell(record: Mapping[str, float | None] | None, target: str) -> str:
    if record is None:
        return "- | -"
    rmse = record["rmse"] / TARGET_MODEL_UNITS[target][1]
    r2 = "-" if record["r2"] is None else f"{record['r2']:.4f}"
    return f"{rmse:.4f} | {r2}"


def _table(
    title: str, columns: Mapping[str, Mapping[str, Any]], targets: tuple[str, ...]
) -> list[str]:
    """Rows: target x model; columns: (name -> figures section with xgboost/polynomial)."""
    head = "| target | model | " + " | ".join(f"{n} RMSE | {n} R^2" for n in columns) + " |"
    rule = "|---|---|" + "---|---|" * len(columns)
    lines = [f"### {title}", "", head, rule]
    for target in targets:
        for model in MODELS:
            cells = [
                _cell(section.get(model, {}).get(target), target) for section in columns.values()
            ]
            lines.append(
                f"| {_LABELS[target]} | {_MODEL_TITLES[model]} | " + " | ".join(cells) + " |"
            )
    return [*lines, ""]


def _learns_sentence(
    learns: Mapping[str, str],
    by_scale: Mapping[str, Mapping] | None,
    scored_on_ln: Sequence[str] = (),
) -> str:
    """Which scale XGBoost learnt each target on, and the CV RMSE that chose it."""
    by_scale = by_scale or {}
    chosen = []
    for target, scores in by_scale.items():
        unit, factor = TARGET_MODEL_UNITS[target]
        unit = "" if unit == "1" else unit
        cv = ", ".join(
            f"{k} {v / factor:.4g}{' ' + unit if unit else ''}" for k, v in scores.items()
        )
        chosen.append(
            f"{_SYMBOLS[target]} on {'ln' if learns.get(target) == 'ln' else 'the value'} ({cv})"
        )
    relative = [_SYMBOLS[t] for t in scored_on_ln]
    logs = [
        _SYMBOLS[t]
        for t, scale in learns.items()
        if scale == "ln" and t not in by_scale and t not in scored_on_ln
    ]
    text = ""
    if relative:
        text += (
            f" XGBoost learns the logarithm of {', '.join(relative)} and its search is scored "
            "by the RMSE of the logarithm, a relative error (a formation's calibration is "
            "judged in percent, Table 3.4)."
        )
    if chosen:
        text += (
            " XGBoost's scale was chosen by the mean cross-validated RMSE on the training rows: "
            + "; ".join(chosen)
            + "."
        )
    if logs:
        text += f" XGBoost learns the logarithm of {', '.join(logs)}."
    if text:
        text += (
            " Held-out RMSE is on the value for every target; the polynomial baseline is eq. "
            "3.30 on the value."
        )
    return text


def calibration_markdown(figures: Mapping[str, Any], plots: tuple[str, ...] = ()) -> str:
    """The report page: tables beside Table 5.1 (E* RMSE in GPa) and links to ``plots``."""
    thesis = figures["thesis_table_5_1"]
    lines = ["# Calibration model: formation properties -> DEM micro-parameters", ""]
    if "dataset_rows" in figures:
        lines += [
            f"Triaxial dataset: {figures['dataset_rows']} rows ({figures['train_rows']} train, "
            f"{figures['test_rows']} held out), sha256 `{figures['dataset_sha256'][:16]}`, code "
            f"`{figures['code_version']}`. Rows are held out by triaxial point (the tests that "
            "share micro-parameters stay on one side of the split and of every fold)."
            + _provenance_sentence(figures.get("dataset_provenance"))
            + _learns_sentence(
                figures.get("xgboost_learns", {}),
                figures.get("xgboost_cv_rmse_by_scale", {}),
                figures.get("xgboost_scored_on_ln", ()),
            ),
            "",
            *_table(
                "Held-out rows beside the thesis's Table 5.1",
                {"ours": figures, "Table 5.1": thesis},
                tuple(t for t in TARGETS if t in figures["xgboost"]),
            ),
        ]
        fixed = figures.get("fixed_targets", {})
        if fixed:
            lines += [
                "Constant in the data, so predicted as that value: "
                + ", ".join(f"{_LABELS[t]} = {v:g}" for t, v in fixed.items())
                + ".",
                "",
            ]
    if "appendix_b" in figures:
        b = figures["appendix_b"]
        columns = {f"ours ({b['scheme']})": b}
        if "thesis_printed_predictions" in b:
            columns["thesis's printed predictions"] = b["thesis_printed_predictions"]
        columns["Table 5.1"] = thesis
        rows = f"{b['rows']} rows ({b['unique_rows']} distinct)" if "rows" in b else "rows"
        lines += [
            f"Appendix B: {rows}; features without the resilient modulus (Appendix B has none)."
            + _appendix_learns(b.get("xgboost_learns", {})),
            "The thesis's fric PolyReg column repeats its emod PolyReg column, so its polynomial",
            "fric scores (and Table 5.1's) score E* predictions against mu.",
            "",
            *_table("Appendix B re-fit", columns, ("effective_modulus", "friction")),
        ]
    lines += [f"![{Path(p).stem}]({Path(p).name})" for p in plots]
    return "\n".join(lines).rstrip() + "\n"


def _provenance_sentence(provenance: Mapping[str, Any] | None) -> str:
    if not provenance:
        return ""
    outside = provenance.get("tests_outside_selection", 0)
    made = provenance.get("tests", 0) + outside
    text = (
        f" The rows are tests of `{Path(str(provenance.get('results', '?'))).name}`: "
        f"{provenance.get('points', '?')} triaxial points, {made} usable tests"
    )
    if (
        isinstance(provenance.get("selection"), dict)
        and "earth_materials" in provenance["selection"]
    ):
        text += f", of which the {provenance.get('tests')} with earth-material properties are kept"
    return text + "."


def _appendix_learns(learns: Mapping[str, list[str]]) -> str:
    """How XGBoost learnt each target in the Appendix B re-fit (the calibrator's pipeline)."""
    parts = []
    for target, scales in learns.items():
        if "ln" not in scales:
            continue
        how = (
            "its search scored by the RMSE of ln, as for our dataset"
            if target in RELATIVE_TARGETS
            else "chosen by CV; scored on the value"
        )
        parts.append(f"ln {_SYMBOLS[target]} ({how})")
    return f" XGBoost learnt {'; '.join(parts)}." if parts else ""


def _to_json(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _to_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_to_json(v) for v in value]
    return value


def _training_plots(training: CalibrationTraining, folder: Path, curves: bool) -> list[Path]:
    paths = []
    for target, fit in training.fits.items():
        label = _LABELS[target]
        predicted = {"XGBoost": fit.xgboost_predicted, "polynomial": fit.polynomial_predicted}
        paths.append(
            plot_predicted_vs_actual(fit.actual, predicted, label, folder / f"pred_{target}.png")
        )
        gains = {k: cumulative_gains(fit.actual, v) for k, v in predicted.items()}
        paths.append(plot_cumulative_gains(gains, label, folder / f"gains_{target}.png"))
        if curves and fit.xgboost.params:
            train = training.train_index
            curve = learning_curve_rmse(
                training.features.values[train],
                training.targets[target][train],
                fit.xgboost.params,
                training.settings,
                groups=training.groups[train],
                log_target=fit.xgboost.log_target,
            )
            paths.append(plot_learning_curve(curve, label, folder / f"learning_{target}.png"))
    test = training.features.values[training.test_index]
    held_out = FeatureMatrix(test, training.features.names)
    varying = {t: f for t, f in training.fits.items() if f.xgboost.params}
    for feature, feature_label in PDP_FEATURES.items():
        pds = {
            _LABELS[t]: partial_dependence_curve(f.xgboost.estimator, held_out, feature)
            for t, f in varying.items()
        }
        if pds:
            paths.append(plot_partial_dependence(pds, feature_label, folder / f"pdp_{feature}.png"))
    return paths


def _appendix_plots(appendix: AppendixBEvaluation, folder: Path) -> list[Path]:
    paths = []
    for target, actual in appendix.actual.items():
        predicted = {
            "XGBoost": appendix.xgboost_predicted[target],
            "polynomial": appendix.polynomial_predicted[target],
        }
        label = _LABELS[target]
        name = f"appendix_b_pred_{target}.png"
        paths.append(plot_predicted_vs_actual(actual, predicted, label, folder / name))
        gains = {k: cumulative_gains(actual, v) for k, v in predicted.items()}
        paths.append(plot_cumulative_gains(gains, label, folder / f"appendix_b_gains_{target}.png"))
    return paths


def write_calibration_report(
    folder: str | Path,
    training: CalibrationTraining | None = None,
    appendix: AppendixBEvaluation | None = None,
    appendix_table: AppendixBTable | None = None,
    learning_curves: bool = True,
) -> dict[str, Path]:
    """Write ``figures.json``, ``calibration.md`` and the PNG plots into ``folder``.

    Returns:
        ``{"figures": json path, "markdown": md path, <png stem>: png path, ...}``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    pngs: list[Path] = []
    if training is not None:
        pngs += _training_plots(training, folder, learning_curves)
    if appendix is not None:
        pngs += _appendix_plots(appendix, folder)
    figures = _to_json(calibration_figures(training, appendix, appendix_table))
    json_path = folder / "figures.json"
    write_text(json_path, json.dumps(figures, indent=2, allow_nan=False) + "\n")
    md_path = folder / "calibration.md"
    write_text(md_path, calibration_markdown(figures, tuple(p.name for p in pngs)))
    return {"figures": json_path, "markdown": md_path, **{p.stem: p for p in pngs}}
