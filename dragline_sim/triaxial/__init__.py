"""The virtual triaxial test of thesis 3.2.2 on the DEM engine, and the properties it yields.

Layers, each importing only those before it: ``settings`` (every choice, one frozen dataclass)
and ``properties`` (pure functions: eq. 3.23-3.27, peak, Mohr-Coulomb) -> ``cell`` (six walls,
servo gains, wall stresses) -> ``specimen`` (radius expansion in the box) -> ``loading``
(isotropic consolidation, then axial loading with recorded curves) -> ``plots`` (PNG of the
curves) -> ``experiment`` (one test; one parameter point at 1, 2, 3 MPa for a sweep).

Typical use::

    from dragline_sim.triaxial import run_triaxial_point
    point = run_triaxial_point(effective_modulus_pa=2.82e9, friction=0.87, stiffness_ratio=1.0)
    point["mean"]["youngs_modulus_pa"], point["mohr_coulomb"]["friction_angle_deg"]

and, for the 1,500-test calibration data of 3.2.3, ``dragline_sim.sweep.run_sweep`` with
``run_triaxial_point`` as the task function and ``grid_tasks`` over E*, mu and k*.

What is assumed (the thesis does not print PFC's FISHTank settings): spheres without rolling
resistance; frictionless rigid walls with the balls' E* (ball-facet stiffness by eq. 3.22); no
gravity; a dense specimen (frictionless radius expansion and consolidation, the test's friction
switched on for loading); strains from the wall positions, as PFC reads them (the platens' own
contact compliance is about 4 % of the elastic axial strain, so E_ym reads about 4 % low; the
lateral stress is constant, so Poisson's ratio is not affected); local damping 0.7 and no
contact dashpots; quasi-static loading at an inertial number of 5e-4. Each choice is a
documented field of :class:`TriaxialSettings`.
"""

from dragline_sim.triaxial.experiment import TriaxialResult, run_triaxial_point, run_triaxial_test
from dragline_sim.triaxial.loading import (
    ConsolidatedSpecimen,
    QuasiStaticError,
    QuasiStaticWarning,
    TriaxialCurves,
    consolidate,
    shear,
)
from dragline_sim.triaxial.plots import plot_curves
from dragline_sim.triaxial.properties import (
    MohrCoulomb,
    PropertyError,
    TriaxialProperties,
    mohr_coulomb,
    triaxial_properties,
)
from dragline_sim.triaxial.settings import TriaxialSettings
from dragline_sim.triaxial.specimen import Specimen, make_specimen

__all__ = [
    "ConsolidatedSpecimen",
    "MohrCoulomb",
    "PropertyError",
    "QuasiStaticError",
    "QuasiStaticWarning",
    "Specimen",
    "TriaxialCurves",
    "TriaxialProperties",
    "TriaxialResult",
    "TriaxialSettings",
    "consolidate",
    "make_specimen",
    "mohr_coulomb",
    "plot_curves",
    "run_triaxial_point",
    "run_triaxial_test",
    "shear",
    "triaxial_properties",
]
