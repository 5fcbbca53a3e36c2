"""The structure of residuals (observed - predicted) against each variable.

For each variable: a linear trend (slope and its p-value, scipy ``linregress``), curvature
(the F-test of a quadratic against the line) and spread (Spearman's rank correlation of
|residual - mean| with the variable, heteroscedasticity); over all rows, the bias (mean, and
the one-sample t-test against zero). Every test of one residual series is one family: a
structure is flagged when its Holm-Bonferroni adjusted p-value (``p_holm``) is below ``ALPHA``,
so with a dozen variables the chance of any false flag stays about ``ALPHA``, not a dozen times
it. Raw p-values are kept beside the adjusted ones.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

ALPHA = 0.05


def _curvature_p(x: np.ndarray, r: np.ndarray) -> float:
    n = len(x)
    if n < 5 or np.ptp(x) == 0:
        return 1.0
    line = np.polyval(np.polyfit(x, r, 1), x)
    quad = np.polyval(np.polyfit(x, r, 2), x)
    rss1, rss2 = float(np.sum((r - line) ** 2)), float(np.sum((r - quad) ** 2))
    if rss2 <= 0:
        return 0.0 if rss1 > 0 else 1.0
    f = (rss1 - rss2) / (rss2 / (n - 3))
    return float(stats.f.sf(f, 1, n - 3))


def holm(p_values: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values, in the order given (each in [0, 1])."""
    m = len(p_values)
    order = sorted(range(m), key=lambda i: p_values[i])
    adjusted = [1.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p_values[i]))
        adjusted[i] = running
    return adjusted


STATISTICS = (("trend", "trend_p"), ("curvature", "curvature_p"), ("spread", "spread_p"))


def structure(residual: np.ndarray, variables: dict[str, np.ndarray], alpha: float = ALPHA) -> dict:
    """Bias and, per variable, trend / curvature / spread statistics (plain floats), with
    Holm-adjusted p-values over all of them and the flags they raise at ``alpha``."""
    residual = np.asarray(residual, float)
    ok = np.isfinite(residual)
    r = residual[ok]
    if len(r) > 2 and np.std(r) > 0:
        bias_p = float(stats.ttest_1samp(r, 0.0).pvalue)
    else:
        bias_p = 1.0
    out = {
        "bias": float(np.mean(r)) if len(r) else math.nan,
        "bias_p": bias_p,
        "std": float(np.std(r, ddof=1)) if len(r) > 1 else math.nan,
        "variables": {},
    }
    for name, values in variables.items():
        x = np.asarray(values, float)[ok]
        if len(x) < 3 or np.ptp(x) == 0:
            continue
        trend = stats.linregress(x, r)
        spread = stats.spearmanr(x, np.abs(r - r.mean()))
        entry = {
            "trend_slope": float(trend.slope),
            "trend_p": float(trend.pvalue),
            "curvature_p": _curvature_p(x, r),
            "spread_rho": float(spread.statistic) if np.isfinite(spread.statistic) else 0.0,
            "spread_p": float(spread.pvalue) if np.isfinite(spread.pvalue) else 1.0,
        }
        out["variables"][name] = entry
    family = [("bias", None)] + [(label, name) for name in out["variables"]
                                 for label, _ in STATISTICS]  # fmt: skip
    raw = [out["bias_p"] if name is None else out["variables"][name][f"{label}_p"]
           for label, name in family]  # fmt: skip
    adjusted = holm(raw)
    out["tests"] = len(family)
    out["alpha"] = alpha
    out["bias_p_holm"] = adjusted[0]
    for (label, name), p_holm in zip(family[1:], adjusted[1:], strict=True):
        entry = out["variables"][name]
        entry[f"{label}_p_holm"] = p_holm
    for entry in out["variables"].values():
        entry["flags"] = [label for label, _ in STATISTICS if entry[f"{label}_p_holm"] < alpha]
    return out


def describe(summary: dict) -> list[str]:
    """One line per finding (Holm-adjusted over the family of tests), for the report."""
    alpha = summary.get("alpha", ALPHA)
    tests = summary.get("tests", 1)
    lines = []
    if summary.get("bias_p_holm", summary["bias_p"]) < alpha:
        lines.append(
            f"bias {summary['bias']:.4g} (t-test p = {summary['bias_p']:.3g}, Holm-adjusted "
            f"{summary.get('bias_p_holm', summary['bias_p']):.3g})"
        )
    for name, v in summary["variables"].items():
        for flag in v["flags"]:
            p, p_holm = v[f"{flag}_p"], v.get(f"{flag}_p_holm", v[f"{flag}_p"])
            detail = f", slope {v['trend_slope']:.4g}" if flag == "trend" else ""
            lines.append(
                f"{flag} against {name} (p = {p:.3g}, Holm-adjusted {p_holm:.3g}{detail})"
            )
    return lines or [
        f"no structure at Holm-adjusted p < {alpha:g} over {tests} tests (no bias, trend, "
        "curvature or spread)"
    ]
