"""The structure of residuals (observed - predicted) against each variable.

For each variable: a linear trend (slope and its p-value, scipy ``linregress``), curvature
(the F-test of a quadratic against the line) and spread (Spearman's rank correlation of
|residual - mean| with the variable, heteroscedasticity); over all rows, the bias (mean, and
the one-sample t-test against zero). A structure is flagged at p < ``ALPHA``.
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


def structure(residual: np.ndarray, variables: dict[str, np.ndarray]) -> dict:
    """Bias and, per variable, trend / curvature / spread statistics (plain floats)."""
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
        entry["flags"] = [
            label
            for label, key in (
                ("trend", "trend_p"),
                ("curvature", "curvature_p"),
                ("spread", "spread_p"),
            )
            if entry[key] < ALPHA
        ]
        out["variables"][name] = entry
    return out


def describe(summary: dict) -> list[str]:
    """One line per finding, for the report."""
    lines = []
    if summary["bias_p"] < ALPHA:
        lines.append(f"bias {summary['bias']:.4g} (t-test p = {summary['bias_p']:.3g})")
    for name, v in summary["variables"].items():
        for flag in v["flags"]:
            p = v[{"trend": "trend_p", "curvature": "curvature_p", "spread": "spread_p"}[flag]]
            detail = f"slope {v['trend_slope']:.4g}" if flag == "trend" else ""
            lines.append(f"{flag} against {name} (p = {p:.3g}{', ' + detail if detail else ''})")
    return lines or ["no structure at p < 0.05 (no bias, trend, curvature or spread)"]
