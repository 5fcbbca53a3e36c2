"""PNG plots of a bucket-fill run folder: filling curve, drag forces, zone densities."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dragline_sim.bucket.measure import ZONE_NAMES
from dragline_sim.files import atomic_path


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_run(folder: str | Path) -> list[Path]:
    """Write filling_curve.png, forces.png and zones.png from the folder's timeseries.csv."""
    from dragline_sim.bucket.run import read_timeseries

    folder = Path(folder)
    s = read_timeseries(folder / "timeseries.csv")
    plt = pyplot()
    written = []
    distance = s["drag_distance_m"]

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(distance, s["payload_t"], color="tab:blue")
    ax.set_xlabel("drag distance (m)")
    ax.set_ylabel("payload (t)", color="tab:blue")
    twin = ax.twinx()
    twin.plot(distance, s["fill_factor"], color="tab:orange", alpha=0.6)
    twin.set_ylabel("fill factor (of rated capacity)", color="tab:orange")
    ax.set_title("Filling curve")
    ax.grid(alpha=0.3)
    written.append(save_figure(fig, folder / "filling_curve.png", plt))

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(distance, s["drag_force_contact_n"] / 1e3, label="contact forces on the bucket")
    ax.plot(distance, s["drag_force_formula_n"] / 1e3, label="eq. 3.36 (f2 + f3 + f4 + f5)")
    ax.plot(distance, s["f4_cutting_n"] / 1e3, label="f4: lip and teeth", alpha=0.6)
    ax.set_xlabel("drag distance (m)")
    ax.set_ylabel("drag force (kN)")
    ax.legend()
    ax.grid(alpha=0.3)
    written.append(save_figure(fig, folder / "forces.png", plt))

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.0), sharey=True)
    for k, name in enumerate(ZONE_NAMES):
        axis = axes[0] if k < 3 else axes[1]
        axis.plot(distance, s[f"zone_{name}_kg_per_m3"] / 1e3, label=f"Region {name}")
    axes[0].set_title("ahead of the lip (I: 5 m, II: 3 m, III: 1 m)")
    axes[1].set_title("in the bucket (IV-VI lower, VII-IX upper; front to rear)")
    for axis in axes:
        axis.set_xlabel("drag distance (m)")
        axis.legend(fontsize=8)
        axis.grid(alpha=0.3)
    axes[0].set_ylabel("zone density (t/m^3)")
    written.append(save_figure(fig, folder / "zones.png", plt))
    return written


def save_figure(fig, path: Path, plt) -> Path:
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def plot_payload_against_density(path: Path, field, simulated, fit) -> Path:
    """Figure 3.30 of the thesis: field payloads, this model's runs and the field's best fit.

    field, simulated: (density kg/m^3, payload t) arrays (N, 2); fit: (slope, intercept)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    field, simulated = np.asarray(field), np.asarray(simulated)
    ax.scatter(field[:, 0], field[:, 1], label="field (O'Beirne, Table 3.6)", color="k")
    if len(simulated):
        ax.scatter(
            simulated[:, 0], simulated[:, 1], label="this model", color="tab:blue", marker="s"
        )
    densities = np.concatenate([field[:, 0], simulated.reshape(-1, 2)[:, 0]])
    grid = np.linspace(densities.min() - 20, densities.max() + 20)
    ax.plot(grid, fit[0] * grid + fit[1], color="k", ls="--", label="field linear best fit")
    ax.set_xlabel("bulk density (kg/m^3)")
    ax.set_ylabel("payload (t)")
    ax.legend()
    ax.grid(alpha=0.3)
    return save_figure(fig, path, plt)
