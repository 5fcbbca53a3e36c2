"""PNG plots of triaxial curves (Agg backend): deviator and volumetric strain against axial
strain, one line per confining pressure, as the thesis's Figure 3.18 shows the loading phase."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from dragline_sim.files import atomic_path
from dragline_sim.triaxial.loading import TriaxialCurves

__all__ = ["plot_curves"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_curves(curves: Sequence[TriaxialCurves], path: str | Path, title: str = "") -> Path:
    """Write sigma_d (MPa) and eps_v (%) against eps_a (%) for each test to ``path`` (PNG).

    Compression positive: a falling eps_v is dilation. Returns the path written.
    """
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 7.2), sharex=True)
    for c in curves:
        label = f"p_c = {c.pressure_pa / 1e6:g} MPa"
        top.plot(100 * c.axial_strain, c.deviatoric_stress_pa / 1e6, label=label, lw=1.2)
        bottom.plot(100 * c.axial_strain, 100 * c.volumetric_strain, label=label, lw=1.2)
    top.set_ylabel("deviatoric stress sigma_a - p_c (MPa)")
    bottom.set_ylabel("volumetric strain (%, compression +)")
    bottom.set_xlabel("axial strain (%)")
    bottom.axhline(0.0, color="0.6", lw=0.6)
    for axis in (top, bottom):
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    if title:
        top.set_title(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path
