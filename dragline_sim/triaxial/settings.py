"""Every choice of the virtual triaxial test in one frozen dataclass, :class:`TriaxialSettings`.

The thesis (3.2.2) fixes the specimen (a 38 mm x 38 mm x 76 mm box), the confining pressures
(1, 2 and 3 MPa) and the quantities recorded; it leaves the rest to PFC's FISHTank defaults,
which are not printed. Each such choice is a field here, with its reason; a sweep passes
overrides as plain JSON values (:meth:`TriaxialSettings.from_mapping` refuses unknown names).

Units are SI: metres, pascals, kilograms, seconds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from dragline_sim.dem import size_distribution
from dragline_sim.errors import ConfigError

__all__ = ["QUASI_STATIC_INERTIAL_NUMBER", "TriaxialSettings"]

#: Inertial number below which a granular flow counts as quasi-static (GDR MiDi 2004,
#: da Cruz et al. 2005): I = strain rate x mean diameter x sqrt(density / pressure).
QUASI_STATIC_INERTIAL_NUMBER = 1e-3


def _default_size_distribution() -> dict[str, Any]:
    return {"kind": "uniform", "r_min_m": 1.0, "r_max_m": 1.5}


@dataclass(frozen=True)
class TriaxialSettings:
    """How a specimen is made, consolidated, sheared and read (all SI).

    Specimen (thesis 3.2.2; generation by radius expansion, as PFC's FISHTank does):
        width_m, height_m: the box, 38 mm x 38 mm x 76 mm as in the thesis.
        particle_count: spheres in the specimen (1,000: about 7.5 mean diameters across the
            38 mm width). Measured at E* = 2.82 GPa, mu = 0.87, p_c = 1 MPa over three seeds:
            mu_f 0.459-0.493 and E_ym 0.86-1.01 GPa with 1,000 (25-50 s a test on one
            thread); with 500, mu_f 0.466-0.492 but E_ym 0.68-0.83 GPa and porosity 0.425
            against 0.416 (the walls' loose layer weighs more), at half the time. CI tests
            use 300.
        size_distribution: a ``dragline_sim.dem.size_distribution.from_config`` table; only
            its *shape* matters, the radii are scaled as a whole to reach ``porosity`` in the
            box. Default: radius uniform by number over [r, 1.5 r], enough spread to avoid
            crystallisation of a monodisperse packing.
        porosity: void fraction the radius expansion (a fixed 5,000 steps) aims at. The
            default 0.40 lies just below where frictionless spheres jam in a box of this
            aspect with this protocol, so the expansion ends jammed with a small excess
            pressure and consolidation relaxes it: the test starts at porosity 0.415-0.417
            with 1,000 balls (reported as ``consolidated_porosity``). With
            ``packing_friction`` 0 the start is the densest state of the protocol whatever
            this target (a lower one only costs consolidation steps); looser specimens need
            ``packing_friction`` > 0.
        particle_density_kg_per_m3: grain density; 2650 (quartz, mudstone grains). It is not
            scaled: at a fixed inertial number the step count of a test does not depend on
            the density (density scaling lengthens the time step and shortens the allowed
            strain rate by the same factor sqrt(rho)).
        packing_friction: contact friction while the specimen is expanded and consolidated;
            0 (frictionless) gives the densest specimen, which shows a peak. The test's own
            friction is switched on after consolidation by a new simulation from the
            positions and velocities; with 0 here nothing is lost at the switch (there are no
            shear springs), with more the shear springs restart from zero.

    Loading (thesis 3.2.2: isotropic pressure on all six walls, then the axial walls move at
    a constant strain rate while the four lateral walls hold p_c):
        inertial_number: the inertial number the axial strain rate is chosen for at p_c,
            strain_rate = I sqrt(p_c / rho) / d_mean (d_mean the number-mean diameter); the
            measured I (with the current mean stress, about p_c or more) is reported and
            stays at or below it. 5e-4, two times below the quasi-static limit 1e-3, and
            half the cost of the earlier 2.5e-4: `bench/triaxial_protocol.py` (two points
            of the earth-material range, two seeds, three pressures) measured against 2.5e-4
            (with the earlier post-peak stop) E_ym -3.1 % (-0.9 % soft, -5 % stiff), nu
            +1.1 % and mu_f +0.1 % (means), against a seed-to-seed scatter of 2.1 %, 4.6 %
            and 3.6 %, at 0.52 of the steps. Earlier, on one specimen (E* = 2.82 GPa,
            mu = 0.87, 1 MPa), the peak deviator read 1.74, 1.69, 1.82 MPa at I = 1.25e-4,
            2.5e-4, 5e-4 and about 2.3 MPa at 9e-4.
        strain_rate_per_s: an explicit axial strain rate (1/s) in place of the one from
            ``inertial_number``; ``None`` to use that.
        max_axial_strain: the test stops here at the latest, and a specimen still hardening
            then "fails" at this strain. 0.15, the failure criterion of the standard
            laboratory triaxial tests (ASTM D7181, D4767, D2850: the peak deviator, or the
            deviator at 15 % axial strain if no peak comes first). Dense frictional
            specimens peak at 1-3 % and stop soon after; a soft, strong one needs the room:
            the peak deviator is at most about E_ym times the strain at the peak, so a cap
            eps bounds mu_f = q / (q + 2 p_c) by E_ym eps / (E_ym eps + 2 p_c). With the
            earlier 0.05 and the Rangal formation's E_ym = 0.28 GPa that bound is 0.875,
            0.78 and 0.70 at 1, 2 and 3 MPa (mean 0.785, below its mu_f of 0.87 whatever the
            micro-parameters); 0.15 lifts it above 0.87 at every pressure.
        post_peak_drop, post_peak_strain: the test stops earlier, once the (smoothed)
            deviator has fallen by ``post_peak_drop`` (a fraction) below its peak *and* the
            axial strain is at least ``post_peak_strain`` beyond the peak's. 0.05 and 0.01:
            the 12 tests of `bench/triaxial_protocol.py`, run to the earlier 0.02 and cut
            where 0.01 would have stopped them, read the same properties to the last digit
            (the peak was behind them each time).
        record_strain_interval, record_elastic_fraction: axial strain between records: the
            smaller of ``record_strain_interval`` (5e-5) and ``record_elastic_fraction`` (0.1)
            times p_c / E*. The thesis recorded every 0.1 mm (1.3e-3 strain); the elastic
            range ends near a few p_c / E_ym, and E_ym is about a third of E*, so the second
            bound keeps about 20 records in the modulus range whatever the contact stiffness
            (at E* = 28 GPa and 1 MPa the first alone gave two).
        time_step_safety: time step as a fraction of sqrt(m/k) for the stiffest (ball-wall)
            contact; 0.2 is well inside the stability limit of velocity Verlet with about six
            contacts a particle (about 0.5 with rotation), the engine's default 0.1 being
            twice as cautious as needed with local damping.
        local_damping: PFC's local (non-viscous) damping of the unbalanced force, 0.7 as PFC
            uses for quasi-static tests. It removes kinetic energy, not steady motion.
        normal_damping_ratio, shear_damping_ratio: contact dashpots beta_n, beta_s; 0, since
            the thesis calibrates them by bucket fills, not triaxial tests (3.2.1).
        wall_friction: friction of the six walls; 0 (lubricated platens and membrane), so
            that the specimen deforms uniformly and wall stresses are principal stresses.
        rolling_friction, rolling_damping_ratio: the balls' type-C rolling resistance mu_r
            and its dashpot eta_r (Ai et al. 2011); 0 (the thesis's model has none). Walls
            have none.
        servo_gain_factor: the wall servo's gain as a fraction of the largest stable one,
            G = factor / (k_wall dt) with k_wall the sum of the wall's contact stiffnesses
            (PFC's triaxial example uses 0.5).
        servo_interval_steps: steps between host updates of the servo targets (face areas
            change as the specimen deforms) and of their integral correction.
        servo_integral_gain: fraction of the mean lateral force error removed at each update;
            the proportional servo alone lags a wall that must follow the specimen's dilation
            (its error is speed / gain), the integral term cancels that lag.
        servo_max_strain_rate_factor: a wall's servo speed is capped at this many times the
            axial loading speed (per metre of specimen); it also caps consolidation speed.
        consolidation_tolerance: consolidation ends when all six wall stresses are within this
            relative error of p_c, twice in a row ``servo_interval_steps`` apart.
        consolidation_max_steps: consolidation fails (ConfigError) beyond this.
        inertial_number_limit, on_dynamic: the quasi-static check. A test whose inertial number
            exceeds the limit raises ``QuasiStaticError`` (``"raise"``) or warns (``"warn"``);
            the requested strain rate is checked before any step is taken.

    Reading the curves (:mod:`dragline_sim.triaxial.properties`):
        modulus_range: Young's modulus (3.23) and Poisson's ratio (3.25) are least-squares
            slopes over the pre-peak records whose deviator lies in this range of the peak
            deviator (0.1 to 0.5: past the seating of the first records, before yielding).
        resilient_fraction: the resilient modulus (3.24) is the secant sigma_d / eps_a where
            the deviator first reaches this fraction of its peak (0.5).
        smoothing_strain: width (axial strain) of the running mean applied to the deviator to
            find its peak and the post-peak drop; 0 uses the raw records.
    """

    width_m: float = 0.038
    height_m: float = 0.076
    particle_count: int = 1000
    size_distribution: Mapping[str, Any] = field(default_factory=_default_size_distribution)
    porosity: float = 0.40
    particle_density_kg_per_m3: float = 2650.0
    packing_friction: float = 0.0

    inertial_number: float = 5e-4
    strain_rate_per_s: float | None = None
    max_axial_strain: float = 0.15
    post_peak_drop: float = 0.05
    post_peak_strain: float = 0.01
    record_strain_interval: float = 5e-5
    record_elastic_fraction: float = 0.1
    time_step_safety: float = 0.2
    local_damping: float = 0.7
    normal_damping_ratio: float = 0.0
    shear_damping_ratio: float = 0.0
    wall_friction: float = 0.0
    rolling_friction: float = 0.0
    rolling_damping_ratio: float = 0.0
    servo_gain_factor: float = 0.5
    servo_interval_steps: int = 20
    servo_integral_gain: float = 0.3
    servo_max_strain_rate_factor: float = 5.0
    consolidation_tolerance: float = 0.005
    consolidation_max_steps: int = 400_000
    inertial_number_limit: float = QUASI_STATIC_INERTIAL_NUMBER
    on_dynamic: str = "raise"

    modulus_range: tuple[float, float] = (0.1, 0.5)
    resilient_fraction: float = 0.5
    smoothing_strain: float = 1e-3

    def __post_init__(self) -> None:
        object.__setattr__(self, "modulus_range", tuple(float(x) for x in self.modulus_range))
        object.__setattr__(self, "size_distribution", dict(self.size_distribution))
        size_distribution.from_config(self.size_distribution)  # raises ConfigError if bad
        positive = (
            "width_m", "height_m", "particle_density_kg_per_m3", "inertial_number",
            "max_axial_strain", "post_peak_strain", "record_strain_interval",
            "record_elastic_fraction",
            "time_step_safety", "servo_gain_factor", "servo_max_strain_rate_factor",
            "consolidation_tolerance", "inertial_number_limit",
        )  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"triaxial setting {name} must be a positive number, got {value}")
        integers = ("particle_count", "servo_interval_steps", "consolidation_max_steps")
        for name in integers:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"triaxial setting {name} must be an integer >= 1, got {value}")
        if self.particle_count < 50:
            raise ConfigError(
                f"particle_count {self.particle_count} is too few for a triaxial specimen; use "
                "at least 50 (a few hundred for CI, about 1,000 for calibration)"
            )
        numbers = (
            "porosity", "post_peak_drop", "resilient_fraction", "servo_integral_gain",
            "local_damping", "packing_friction", "wall_friction", "smoothing_strain",
            "rolling_friction", "normal_damping_ratio", "shear_damping_ratio",
            "rolling_damping_ratio",
        )  # fmt: skip
        for name in numbers:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"triaxial setting {name} must be a number, got {value!r}")
        fractions = {
            "porosity": (0.0, 1.0),
            "post_peak_drop": (0.0, 1.0),
            "resilient_fraction": (0.0, 1.0),
            "servo_integral_gain": (0.0, 1.0),
        }
        for name, (lo, hi) in fractions.items():
            value = getattr(self, name)
            if not lo < value < hi:
                raise ConfigError(f"triaxial setting {name} must lie in ({lo}, {hi}), got {value}")
        if self.servo_gain_factor >= 1.0:
            raise ConfigError(
                f"servo_gain_factor {self.servo_gain_factor} would make the wall servo unstable; "
                "use a value below 1 (0.5 is PFC's)"
            )
        if not 0.0 <= self.local_damping < 1.0:
            raise ConfigError(f"local_damping must lie in [0, 1), got {self.local_damping}")
        for name in ("packing_friction", "wall_friction", "smoothing_strain", "rolling_friction"):
            if not (getattr(self, name) >= 0.0 and math.isfinite(getattr(self, name))):
                raise ConfigError(
                    f"triaxial setting {name} must be >= 0 and finite, got {getattr(self, name)}"
                )
        for name in ("normal_damping_ratio", "shear_damping_ratio", "rolling_damping_ratio"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ConfigError(
                    f"triaxial setting {name} must lie in [0, 1) (a fraction of critical "
                    f"damping), got {getattr(self, name)}"
                )
        lo, hi = self.modulus_range if len(self.modulus_range) == 2 else (1.0, 0.0)
        if not 0.0 <= lo < hi <= 1.0:
            raise ConfigError(
                f"modulus_range must be two fractions of the peak, 0 <= lo < hi <= 1, got "
                f"{self.modulus_range}"
            )
        if self.strain_rate_per_s is not None and not self.strain_rate_per_s > 0:
            raise ConfigError(f"strain_rate_per_s must be positive, got {self.strain_rate_per_s}")
        if self.on_dynamic not in ("raise", "warn"):
            raise ConfigError(f"on_dynamic must be 'raise' or 'warn', got {self.on_dynamic!r}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None = None, **more: Any) -> TriaxialSettings:
        """Settings from JSON-like values (lists become tuples); unknown names are an error."""
        merged = {**(values or {}), **more}
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(merged) - known)
        if unknown:
            raise ConfigError(f"unknown triaxial settings {unknown}; valid names: {sorted(known)}")
        return cls(**merged)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON values (tuples become lists)."""
        out = dataclasses.asdict(self)
        out["modulus_range"] = list(self.modulus_range)
        return out

    def record_interval(self, pressure_pa: float, effective_modulus_pa: float) -> float:
        """Axial strain between records: min(record_strain_interval, fraction p_c / E*)."""
        return min(
            self.record_strain_interval,
            self.record_elastic_fraction * pressure_pa / effective_modulus_pa,
        )

    def strain_rate(self, pressure_pa: float, mean_diameter_m: float) -> float:
        """Axial strain rate (1/s): ``strain_rate_per_s``, or I sqrt(p / rho) / d from I.

        pressure_pa: confining pressure p_c (Pa); mean_diameter_m: number-mean diameter (m).
        """
        if self.strain_rate_per_s is not None:
            return float(self.strain_rate_per_s)
        return (
            self.inertial_number
            * math.sqrt(pressure_pa / self.particle_density_kg_per_m3)
            / mean_diameter_m
        )
