"""One triaxial test, and one parameter point (three confining pressures) for a sweep.

:func:`run_triaxial_test` consolidates a specimen to one confining pressure, shears it and
reads its properties (:class:`TriaxialResult`). :func:`run_triaxial_point` is the function a
sweep calls (``dragline_sim.sweep.run_sweep(run_triaxial_point, tasks, ...)``): for one set of
contact parameters (E*, mu, k*) it packs one specimen, tests it at each pressure (the same
packing each time, as repeating a test at 1, 2 and 3 MPa does, thesis 3.2.2), fits the
Mohr-Coulomb envelope and returns plain JSON values.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dragline_sim.errors import DraglineSimError
from dragline_sim.triaxial.loading import (
    TriaxialCurves,
    check_requested_rate,
    consolidate,
    shear,
)
from dragline_sim.triaxial.properties import (
    TriaxialProperties,
    mohr_coulomb,
    triaxial_properties,
)
from dragline_sim.triaxial.settings import TriaxialSettings
from dragline_sim.triaxial.specimen import Specimen, make_specimen

__all__ = ["TriaxialResult", "run_triaxial_point", "run_triaxial_test"]

#: Properties averaged over the pressures of a point (the thesis's features, 3.2.3-3.2.4).
AVERAGED = (
    "youngs_modulus_pa",
    "resilient_modulus_pa",
    "poisson_ratio",
    "thesis_poisson_ratio",
    "shear_modulus_pa",
    "elastic_shear_modulus_pa",
    "friction_coefficient",
    "friction_angle_deg",
)


@dataclass(frozen=True)
class TriaxialResult:
    """One test: its curves, its properties and how it ran.

    consolidated_porosity: void fraction at p_c before loading; consolidation_steps and steps
    (loading) count time steps; wall_time_s: consolidation and loading, seconds.
    """

    effective_modulus_pa: float
    friction: float
    stiffness_ratio: float
    pressure_pa: float
    curves: TriaxialCurves
    properties: TriaxialProperties
    consolidated_porosity: float
    consolidation_steps: int
    wall_time_s: float

    @property
    def inertial_number_max(self) -> float:
        return float(np.max(self.curves.inertial_number))

    @property
    def inertial_number_mean(self) -> float:
        return float(np.mean(self.curves.inertial_number))

    @property
    def peak_before_end(self) -> bool:
        """Whether the peak lies before the last record (else the test ended still hardening,
        and the 'peak' is the deviator at ``max_axial_strain``)."""
        return bool(self.properties.peak_axial_strain < self.curves.axial_strain[-1])

    def summary(self) -> dict[str, Any]:
        """Plain JSON values: the properties and the run's checks, no curves."""
        curves = self.curves
        wall_errors = np.abs(
            np.stack([curves.stress_x_pa, curves.stress_y_pa]) / curves.pressure_pa - 1
        )
        return {
            "pressure_pa": self.pressure_pa,
            **self.properties.as_dict(),
            "peak_before_end": self.peak_before_end,
            "consolidated_porosity": self.consolidated_porosity,
            "inertial_number_max": self.inertial_number_max,
            "inertial_number_mean": self.inertial_number_mean,
            "lateral_stress_error_max": float(np.max(curves.lateral_stress_error)),
            "lateral_stress_error_each_axis_max": float(np.max(wall_errors)),
            "strain_rate_per_s": curves.strain_rate_per_s,
            "dt_s": curves.dt_s,
            "final_axial_strain": float(curves.axial_strain[-1]),
            "loading_steps": curves.steps,
            "consolidation_steps": self.consolidation_steps,
            "wall_time_s": self.wall_time_s,
        }


def run_triaxial_test(
    specimen: Specimen,
    effective_modulus_pa: float,
    friction: float,
    stiffness_ratio: float,
    pressure_pa: float,
    settings: TriaxialSettings,
) -> TriaxialResult:
    """Consolidate ``specimen`` to ``pressure_pa``, shear it, read its properties."""
    start = time.perf_counter()
    check_requested_rate(
        settings, pressure_pa, specimen.mean_diameter_m, specimen.density_kg_per_m3
    )  # before the consolidation's cost
    consolidated = consolidate(
        specimen, effective_modulus_pa, stiffness_ratio, pressure_pa, settings
    )
    curves = shear(consolidated, effective_modulus_pa, friction, stiffness_ratio, settings)
    window = max(1, round(settings.smoothing_strain / _record_strain(curves)))
    properties = triaxial_properties(
        curves.axial_strain,
        curves.radial_strain,
        curves.axial_stress_pa,
        pressure_pa,
        modulus_range=settings.modulus_range,
        resilient_fraction=settings.resilient_fraction,
        smoothing_window=window,
    )
    return TriaxialResult(
        effective_modulus_pa=float(effective_modulus_pa),
        friction=float(friction),
        stiffness_ratio=float(stiffness_ratio),
        pressure_pa=float(pressure_pa),
        curves=curves,
        properties=properties,
        consolidated_porosity=consolidated.porosity,
        consolidation_steps=consolidated.steps,
        wall_time_s=time.perf_counter() - start,
    )


def _record_strain(curves: TriaxialCurves) -> float:
    """Mean axial strain between records."""
    if len(curves.axial_strain) < 2:
        return math.inf
    return float(
        (curves.axial_strain[-1] - curves.axial_strain[0]) / (len(curves.axial_strain) - 1)
    )


def run_triaxial_point(
    effective_modulus_pa: float,
    friction: float,
    stiffness_ratio: float = 1.0,
    pressures_pa: Sequence[float] = (1e6, 2e6, 3e6),
    seed: int = 0,
    *,
    plot_path: str | None = None,
    include_curves: bool = False,
    **settings: Any,
) -> dict[str, Any]:
    """Triaxial tests of one parameter point at each confining pressure, as JSON values.

    effective_modulus_pa: E* (Pa); friction: mu; stiffness_ratio: k*; pressures_pa: p_c (Pa);
    seed: the specimen's packing seed; plot_path: write the curves' PNG there (optional);
    include_curves: add the curves (lists) to each test's entry; settings: overrides of
    :class:`TriaxialSettings` fields (plain JSON values).

    Returns ``{"tests": [one summary per pressure], "mean": {property: mean over pressures},
    "mohr_coulomb": {...} (or None with "mohr_coulomb_error"), "inertial_number_max",
    "inertial_number_mean", "quasi_static", "wall_time_s", "time_per_test_s", "specimen": {...},
    "settings": {...}}`` (see :meth:`TriaxialResult.summary` for a test's fields).
    """
    start = time.perf_counter()
    config = TriaxialSettings.from_mapping(settings)
    pressures = [float(p) for p in pressures_pa]
    if not pressures:
        raise DraglineSimError("run_triaxial_point needs at least one confining pressure")
    specimen = make_specimen(config, effective_modulus_pa, stiffness_ratio, seed)
    specimen_time = time.perf_counter() - start
    results = [
        run_triaxial_test(specimen, effective_modulus_pa, friction, stiffness_ratio, p, config)
        for p in pressures
    ]
    tests = []
    for result in results:
        entry = result.summary()
        if include_curves:
            entry["curves"] = result.curves.as_dict()
        tests.append(entry)
    out: dict[str, Any] = {
        "effective_modulus_pa": float(effective_modulus_pa),
        "friction": float(friction),
        "stiffness_ratio": float(stiffness_ratio),
        "seed": int(seed),
        "tests": tests,
        "mean": {name: float(np.mean([t[name] for t in tests])) for name in AVERAGED},
        "inertial_number_max": max(r.inertial_number_max for r in results),
        "inertial_number_mean": float(np.mean([r.inertial_number_mean for r in results])),
        "quasi_static": all(r.inertial_number_max <= config.inertial_number_limit for r in results),
        "specimen": {
            "particle_count": specimen.particle_count,
            "mean_diameter_m": specimen.mean_diameter_m,
            "packed_porosity": specimen.porosity,
            "wall_time_s": specimen_time,
        },
        "settings": config.to_dict(),
    }
    try:
        envelope = mohr_coulomb(
            pressures, [r.properties.peak_deviatoric_stress_pa for r in results]
        )
        out["mohr_coulomb"] = envelope.as_dict()
    except DraglineSimError as err:
        out["mohr_coulomb"] = None
        out["mohr_coulomb_error"] = str(err)
    if plot_path is not None:
        from dragline_sim.triaxial.plots import plot_curves

        title = (
            f"E* = {effective_modulus_pa / 1e9:.3g} GPa, mu = {friction:g}, "
            f"k* = {stiffness_ratio:g}"
        )
        out["plot"] = str(plot_curves([r.curves for r in results], Path(plot_path), title=title))
    out["wall_time_s"] = time.perf_counter() - start
    out["time_per_test_s"] = float(np.mean([r.wall_time_s for r in results]))
    return out
