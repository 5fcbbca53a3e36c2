"""The loop's report: ``report.md``, ``figures.json`` and the residual plots (docs/loop.md)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from dragline_sim.files import atomic_path, write_text
from dragline_sim.loop.dataset import MIN_ROWS_FOR_EFFECTS
from dragline_sim.loop.decide import LoopResult
from dragline_sim.loop.residuals import describe

SMALL_DATASET_ROWS = 15


def _json_safe(value):
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def plot_residuals(path: Path, result: LoopResult) -> Path:
    """Residuals against every variable, before (baseline) and after (the chosen effect)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    variables = result.dataset.variables()
    predicted = f"predicted_{result.dataset.outcome.name}"
    if np.ptp(result.dataset.observed) > 0:  # else a slope of -1 by construction (decide.py)
        variables[predicted] = result.baseline.prediction
    names = list(variables)
    if not names:  # no condition varies (a single measured value): measured beside the model
        fig, ax = plt.subplots(figsize=(4.8, 3.6))
        rows = np.arange(len(result.dataset.observed))
        ax.plot(rows, result.dataset.observed, "o", ms=8, label="measured")
        ax.plot(rows, result.baseline.prediction, "s", ms=8, label="model")
        ax.set_xticks(rows)
        ax.set_xlabel("row")
        ax.set_ylabel(f"{result.dataset.outcome.name} ({result.dataset.outcome.unit})")
        ax.set_title(f"{result.dataset.name}: measured and model")
        ax.legend()
        fig.tight_layout()
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        return path
    fig, axes = plt.subplots(
        2, len(names), figsize=(3.6 * len(names), 6.0), squeeze=False, sharey="row"
    )
    unit = result.dataset.outcome.unit
    rows = (
        ("before (baseline)", result.residual_before),
        (f"after ({' + '.join(result.chosen_effects) or 'none'})", result.residual_after),
    )
    for row, (label, residual) in enumerate(rows):
        for col, name in enumerate(names):
            ax = axes[row, col]
            x = variables[name]
            if name == predicted and row == 1:
                x = result.final.prediction
            ax.axhline(0.0, color="0.6", lw=0.8)
            ax.plot(x, residual, "o", ms=4)
            if len(x) > 2 and np.ptp(x) > 0:
                order = np.argsort(x)
                ax.plot(x[order], np.polyval(np.polyfit(x, residual, 1), x[order]), "-", lw=1)
            unit_x = result.dataset.outcome.unit if name == predicted else None
            ax.set_xlabel(f"{name} ({unit_x or result.dataset.unit_of(name) or '-'})")
            if col == 0:
                ax.set_ylabel(f"observed - model ({unit})\n{label}")
    fig.suptitle(f"{result.dataset.name}: residuals before and after")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def plot_candidates(path: Path, result: LoopResult) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ["baseline", *[c.name for c in result.candidates]]
    errors = [result.baseline_error, *[c.held_out_error for c in result.candidates]]
    colors = ["0.5"] + ["tab:green" if c.supported else "tab:red" for c in result.candidates]
    fig, ax = plt.subplots(figsize=(1.2 * len(names) + 2, 3.6))
    ax.bar(names, errors, color=colors)
    limit = (1.0 - result.rule.min_improvement) * result.baseline_error
    ax.axhline(limit, ls="--", color="k", lw=0.8, label="needed to be chosen")
    ax.set_ylabel(f"held-out {result.dataset.metric}")
    ax.set_title("candidate effects (green: supported)")
    ax.legend(fontsize=8)
    plt.setp(ax.get_xticklabels(), rotation=30, ha="right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def _candidate_table(result: LoopResult, step) -> list[str]:
    metric = result.dataset.metric
    start = " + ".join(step.start.effects) or "baseline"
    lines = [
        f"### Step {step.index}: added to {start}",
        "",
        f"| effect added | parameters | held-out {metric} | change | AICc | Wilcoxon p "
        f"(< {step.threshold:.2g}) | supported |",
        "|---|---|---|---|---|---|---|",
        f"| ({start}) | | {step.start_error:.4g} | | {step.start.aicc:.2f} | | |",
    ]
    for c in step.candidates:
        own = {p.name for p in result.model.effect(c.name).parameters}
        params = ", ".join(f"{k} = {v:.4g}" for k, v in c.fit.params.items() if k in own)
        aicc = "inf" if not math.isfinite(c.fit.aicc) else f"{c.fit.aicc:.2f}"
        change = -100.0 * (1.0 - c.held_out_error / step.start_error) if step.start_error else 0.0
        mark = "yes" if c.supported else "no"
        if step.chosen is c:
            mark = "**chosen**"
        lines.append(
            f"| {c.name} | {params} | {c.held_out_error:.4g} | {change:+.0f} % | {aicc} | "
            f"{c.p_value:.2g} | {mark} |"
        )
    reasons = [f"- {c.name}: {'; '.join(c.reasons)}" for c in step.candidates if not c.supported]
    if reasons:
        lines += ["", "Not supported:", "", *reasons]
    for out, into, trial in step.swaps:
        lines += [
            "",
            f"Then {out} was replaced by {into} (held-out {metric} {trial.held_out_error:.4g}, "
            f"AICc {trial.fit.aicc:.2f}: both lower).",
        ]
    return [*lines, ""]


def write_report(folder: str | Path, result: LoopResult) -> dict:
    """Write report.md, figures.json, residuals.png and candidates.png into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    figures = _json_safe(result.figures())
    write_text(folder / "figures.json", json.dumps(figures, indent=2) + "\n")
    plot_residuals(folder / "residuals.png", result)
    if result.candidates:
        plot_candidates(folder / "candidates.png", result)
    data, metric = result.dataset, result.dataset.metric
    unit = figures["metric_unit"]

    def number(value) -> str:
        return "n/a" if value is None else f"{value:.4g}"

    lines = [
        f"# Loop report: {data.name}",
        "",
        f"**Verdict: {figures['chosen_effect']}.** {figures['verdict']}",
        "",
        f"**Data** ({len(data)} row{'' if len(data) == 1 else 's'}; outcome "
        f"`{data.outcome.name}` in {data.outcome.unit}): "
        f"{data.description}",
        "",
        f"**Model** `{result.model.name}`: {result.model.description}.",
        "",
        (f"In-sample {metric} {figures['error_before_in_sample']:.4g} {unit} (too few rows "
         "to hold any out"  # fmt: skip
         if result.too_few_rows else
         f"Held-out {metric} {number(figures['error_before'])} {unit} before, "
         f"{number(figures['error_after'])} {unit} after ({figures['validation']} "
         "cross-validation")
        + ("; rows weighted by the model's noise scale" if figures["weights"]["kind"] != "equal"
           else "")  # fmt: skip
        + ("; Huber loss" if result.rule.loss == "huber" else "")
        + ").",
        "",
        f"Decision rule: {result.rule_text()}.",
        "",
    ]
    extra = figures.get("model_figures") or {}
    if "thesis_weighted_error_pct_before" in extra:
        lines += [
            f"Thesis metric of Table 3.6 (the {extra['simulated_runs']} simulated payloads "
            f"against the field fit): {extra['thesis_weighted_error_pct_before']:.2f} % as run, "
            + (
                f"{extra['thesis_weighted_error_pct_after']:.2f} % with the chosen effects "
                if result.chosen_effects
                else "no effect chosen "
            )
            + f"(thesis PFC model {extra['thesis_weighted_error_pct_of_pfc']:.2f} %).",
            "",
        ]
    grid = extra.get("dem_grid")
    if grid:
        lines += [
            f"DEM grid: {grid['grid_points']} points, {grid['records_reused']} read from "
            f"`{Path(grid['results']).name}`, {grid['records_computed']} computed; "
            f"{grid['stale_records_not_used']} cached record(s) made with other settings or "
            f"another code version were not used (code version {grid['code_version']}).",
            "",
        ]
    if result.model.declared:
        declared = ", ".join(f"{k} = {v:.5g}" for k, v in figures["declared_parameters"].items())
        lines += [f"Declared parameters, calibrated first: {declared}.", ""]
    if result.too_few_rows:
        lines += [
            "## What would close the gap (not a test)",
            "",
            f"Each effect's parameter fitted to the {len(data)} row(s). On so few rows every "
            "one-parameter effect can match the measurement, so this says how large each "
            "effect would have to be, not which (if any) is the cause.",
            "",
            f"| effect | parameters | in-sample {metric} |",
            "|---|---|---|",
            *(
                f"| {c['effect']} | "
                + ", ".join(f"{k} = {v:.4g}" for k, v in c["parameters"].items())
                + (" (at its bound: it cannot close the gap)" if c["at_bound"] else "")
                + f" | {c['error_in_sample']:.3g} |"
                for c in figures["closing_parameters_untested"]
            ),
            "",
        ]
    else:
        lines += ["## Residuals of the baseline", ""]
        lines += [f"- {line}" for line in describe(result.structure_before)]
        lines += ["", "## Forward selection", ""]
        for step in result.steps:
            lines += _candidate_table(result, step)
        lines += ["## Residuals after the final model", ""]
        lines += [f"- {line}" for line in describe(result.structure_after)]
    if figures["unexplained_structure"]:
        lines += ["", "Unexplained (no effect of the library removes it):", ""]
        for u in figures["unexplained_structure"]:
            lines.append(
                f"- unexplained: residual {u['statistic']} against {u['variable']} "
                f"(p = {u['p']:.3g}, Holm-adjusted {u['p_holm']:.3g}); an empirical term in "
                f"it changes the held-out error by {-100 * u['empirical_gain']:+.0f} %"
            )
    if figures["outliers"]:
        lines += ["", f"Rows rejected by the robust fit (0-based): {figures['outliers']}."]
    lines += ["", "![residuals](residuals.png)", ""]
    if result.candidates:
        lines += ["![candidates](candidates.png)", ""]
    candidates = max(len(result.model.effects if result.too_few_rows else result.candidates), 1)
    if result.too_few_rows or 0.5 ** len(data) >= result.rule.alpha / candidates:
        lines += [
            "## Too few rows for the rule",
            "",
            f"With {len(data)} row(s) the smallest one-sided Wilcoxon p-value is "
            f"2^-{len(data)} = {0.5 ** len(data):.3g}, not below {result.rule.alpha:g} / "
            f"{candidates} candidates: the rule cannot support any effect on these data, "
            "whatever the errors."
            + ("" if result.too_few_rows else " The candidates' figures above still show which "
               "effects would close the gap."),  # fmt: skip
            "",
        ]
    if MIN_ROWS_FOR_EFFECTS <= len(data) < SMALL_DATASET_ROWS:
        lines += [
            "## What these data can support",
            "",
            f"With {len(data)} rows, leave-one-out errors are themselves uncertain, a "
            "one-parameter effect is the most the rule can support (AICc's penalty grows "
            "fast as parameters approach the row count), and effects that predict the same "
            "change (a scale and an offset over a narrow range of conditions) cannot be told "
            "apart: a supported effect says the data need *an* effect of that shape, not that "
            "its physical cause is proven.",
            "",
        ]
    write_text(folder / "report.md", "\n".join(lines))
    return figures
