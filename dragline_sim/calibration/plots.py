"""PNG plots of the calibration model's evaluation (Figures 3.15-3.16, 5.1-5.6, 5.9-5.12).

Each function draws one figure from already computed arrays and returns the written path;
matplotlib runs headless (Agg).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from dragline_sim.calibration.evaluation import CumulativeGains, LearningCurve, PartialDependence
from dragline_sim.files import atomic_path

__all__ = [
    "plot_cumulative_gains",
    "plot_learning_curve",
    "plot_partial_dependence",
    "plot_predicted_vs_actual",
]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    _pyplot().close(fig)
    return path


def plot_predicted_vs_actual(
    actual: np.ndarray, predicted: Mapping[str, np.ndarray], label: str, path: str | Path
) -> Path:
    """Scatter of each model's predictions against the actual values, with the 1:1 line."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for name, values in predicted.items():
        slope = np.polyfit(actual, values, 1)[0] if np.ptp(actual) > 0 else float("nan")
        ax.scatter(actual, values, s=12, alpha=0.7, label=f"{name} (fit slope {slope:.2f})")
    low = min(np.min(actual), *(np.min(v) for v in predicted.values()))
    high = max(np.max(actual), *(np.max(v) for v in predicted.values()))
    ax.plot([low, high], [low, high], "k--", lw=1, label="1:1")
    ax.set_xlabel(f"actual {label}")
    ax.set_ylabel(f"predicted {label}")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_cumulative_gains(
    gains: Mapping[str, CumulativeGains], label: str, path: str | Path
) -> Path:
    """Bin means of actual (one line) and each model's predictions against bin number."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    first = next(iter(gains.values()))
    bins = np.arange(1, first.actual_mean.size + 1)
    ax.plot(bins, first.actual_mean, "k-o", ms=3, label="actual")
    for name, g in gains.items():
        ax.plot(bins, g.predicted_mean, "-o", ms=3, label=name)
    ax.set_xlabel(f"bin ({int(first.counts[0])} rows, ascending actual value)")
    ax.set_ylabel(f"mean {label}")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_learning_curve(curve: LearningCurve, label: str, path: str | Path) -> Path:
    """Cross-validated RMSE of both models against the number of training rows."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(curve.train_sizes, curve.xgboost_rmse, "-o", ms=3, label="XGBoost")
    ax.plot(curve.train_sizes, curve.polynomial_rmse, "-s", ms=3, label="polynomial regression")
    ax.set_xlabel("training rows")
    ax.set_ylabel(f"cross-validated RMSE, {label}")
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_partial_dependence(
    curves: Mapping[str, PartialDependence], feature_label: str, path: str | Path
) -> Path:
    """One panel per target: partial dependence on one feature (Figures 5.9-5.12)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(curves), figsize=(4.5 * len(curves), 4), squeeze=False)
    for ax, (target_label, pd) in zip(axes[0], curves.items(), strict=True):
        ax.plot(pd.grid, pd.average, "-")
        ax.set_xlabel(feature_label)
        ax.set_ylabel(f"partial dependence, {target_label}")
    return _save(fig, path)
