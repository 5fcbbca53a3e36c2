"""The test procedure of thesis 3.2.2: isotropic consolidation, then axial loading.

1. :func:`consolidate`: all six walls are servo-controlled to the confining pressure p_c (each
   wall's target force is p_c times its current face area, updated every
   ``servo_interval_steps`` as the box changes, with the integral correction described
   below), with the specimen's ``packing_friction``, until every wall stress is within
   ``consolidation_tolerance`` of p_c at five checks in a row. The excess pressure the radius
   expansion left is relaxed on the way.
2. :func:`shear`: the contact friction of the test is switched on (a new simulation from the
   consolidated positions and velocities; with a frictionless packing no spring force is
   dropped), the two axial walls move towards each other at a constant speed, so that the
   engineering axial strain rate eps_dot = 2 v / H_0 is constant, and the four lateral walls
   keep p_c by servo (proportional, with an integral correction of the target on the host, see
   :class:`~dragline_sim.triaxial.settings.TriaxialSettings`). A record is taken at fixed
   axial-strain intervals (:meth:`TriaxialSettings.record_interval`, :class:`TriaxialCurves`).
   The test stops past the peak or at ``max_axial_strain``.

Conventions: compression positive for stresses and strains; strains are engineering strains
from the start of axial loading: eps_a = (H_0 - H) / H_0, eps_x = (W_0x - W_x) / W_0x (negative
when the specimen bulges out), eps_r = (eps_x + eps_y) / 2, eps_v = (V_0 - V) / V_0 (negative
when it dilates). sigma_d = sigma_a - p_c (the thesis's deviatoric stress).
"""

from __future__ import annotations

import math
import warnings
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.errors import ConfigError, DraglineSimError
from dragline_sim.triaxial.cell import AXIAL, LATERAL, box_of, build_cell, face_areas, wall_forces
from dragline_sim.triaxial.settings import TriaxialSettings
from dragline_sim.triaxial.specimen import Specimen, box_porosity, packing_model

__all__ = [
    "ConsolidatedSpecimen",
    "PeakWatch",
    "QuasiStaticError",
    "QuasiStaticWarning",
    "TriaxialCurves",
    "check_requested_rate",
    "consolidate",
    "inertial_number",
    "shear",
    "wall_model",
]

_CONSOLIDATED_CHECKS = 5  # consecutive checks within tolerance that end consolidation
# the servos' integral term: it integrates only while a wall's force is within this fraction of
# its target (no wind-up during a large transient) and is capped at this fraction of the target
_INTEGRATE_WITHIN = 0.1
_OFFSET_LIMIT = 0.5


class QuasiStaticError(DraglineSimError):
    """A triaxial test ran (or would run) above the quasi-static inertial number."""


class QuasiStaticWarning(UserWarning):
    """A triaxial test ran above the quasi-static inertial number (``on_dynamic="warn"``)."""


def inertial_number(
    strain_rate_per_s: float, mean_diameter_m: float, density_kg_per_m3: float, pressure_pa
):
    """I = eps_dot d sqrt(rho / p) (GDR MiDi 2004), dimensionless; ``pressure_pa`` may be an
    array (the mean stress of each record)."""
    return (
        strain_rate_per_s * mean_diameter_m * np.sqrt(density_kg_per_m3 / np.asarray(pressure_pa))
    )


def wall_model(
    effective_modulus_pa: float, stiffness_ratio: float, settings: TriaxialSettings
) -> LinearContactModel:
    """The walls' contact model: the balls' E* and k* (eq. 3.19-3.22 for ball-facet contacts),
    ``wall_friction`` (0: lubricated platens and membrane), no dashpot."""
    return LinearContactModel(
        effective_modulus=effective_modulus_pa,
        stiffness_ratio=stiffness_ratio,
        friction=settings.wall_friction,
    )


@dataclass(frozen=True)
class ConsolidatedSpecimen:
    """A specimen at the isotropic confining pressure, ready for axial loading.

    position, velocity, spin: (N, 3) m, m/s, rad/s; radius (N,) m; box_lo, box_hi (3,) m;
    wall_stress_pa (6,) the six wall stresses at the end (wall order of ``cell.WALL_NAMES``);
    dt the time step (s) used, kept for the loading; steps taken.
    """

    position: np.ndarray
    velocity: np.ndarray
    spin: np.ndarray
    radius: np.ndarray
    box_lo: np.ndarray
    box_hi: np.ndarray
    density_kg_per_m3: float
    pressure_pa: float
    wall_stress_pa: np.ndarray
    dt: float
    steps: int

    @property
    def porosity(self) -> float:
        return box_porosity(self.radius, self.box_lo, self.box_hi)

    @property
    def mean_diameter_m(self) -> float:
        return 2.0 * float(np.mean(self.radius))


def consolidate(
    specimen: Specimen,
    effective_modulus_pa: float,
    stiffness_ratio: float,
    pressure_pa: float,
    settings: TriaxialSettings,
) -> ConsolidatedSpecimen:
    """Isotropic consolidation to ``pressure_pa`` with six servo walls (stage 1 of 3.2.2).

    Raises ConfigError when it does not converge within ``consolidation_max_steps``.
    """
    if not (pressure_pa > 0 and math.isfinite(pressure_pa)):
        raise ConfigError(f"confining pressure must be positive, got {pressure_pa} Pa")
    lo, hi = specimen.box_lo.astype(float), specimen.box_hi.astype(float)
    strain_rate = settings.strain_rate(pressure_pa, specimen.mean_diameter_m)
    sim = build_cell(
        specimen.position,
        specimen.radius,
        lo,
        hi,
        specimen.density_kg_per_m3,
        ball_model=packing_model(effective_modulus_pa, stiffness_ratio, settings),
        wall_model=wall_model(effective_modulus_pa, stiffness_ratio, settings),
        servo_targets_n=pressure_pa * face_areas(lo, hi),
        wall_velocity=np.zeros(6),
        servo_gain_factor=settings.servo_gain_factor,
        servo_max_speed=_servo_speed_caps(lo, hi, strain_rate, settings),
        time_step_safety=settings.time_step_safety,
        local_damping=settings.local_damping,
    )
    within = 0
    stress = np.zeros(6)
    offset = np.zeros(6)
    while sim.step_count < settings.consolidation_max_steps:
        sim.step(settings.servo_interval_steps)
        stress = _update_servos(sim, pressure_pa, offset, range(6), settings.servo_integral_gain)
        close = np.max(np.abs(stress / pressure_pa - 1.0)) < settings.consolidation_tolerance
        within = within + 1 if close else 0
        if within >= _CONSOLIDATED_CHECKS:
            lo, hi = box_of(sim)
            return ConsolidatedSpecimen(
                position=sim.position.copy(),
                velocity=sim.velocity.copy(),
                spin=sim.spin.copy(),
                radius=sim.radius.copy(),
                box_lo=lo,
                box_hi=hi,
                density_kg_per_m3=specimen.density_kg_per_m3,
                pressure_pa=float(pressure_pa),
                wall_stress_pa=stress,
                dt=sim.dt,
                steps=sim.step_count,
            )
    raise ConfigError(
        f"consolidation to {pressure_pa:.4g} Pa did not converge in "
        f"{settings.consolidation_max_steps} steps (wall stresses {np.round(stress).tolist()} Pa); "
        "raise consolidation_max_steps or consolidation_tolerance, or lower servo_gain_factor"
    )


def _servo_speed_caps(lo, hi, strain_rate: float, settings: TriaxialSettings) -> np.ndarray:
    """Largest servo speed (6,) m/s of each wall: the factor times the loading strain rate times
    half the box's extent along the wall's normal."""
    extent = np.asarray(hi) - np.asarray(lo)
    half = 0.5 * np.repeat(extent, 2)
    return settings.servo_max_strain_rate_factor * strain_rate * half


@dataclass(frozen=True)
class TriaxialCurves:
    """The records of one axial loading, compression positive (see the module docstring).

    Arrays (R,), one entry per record, the first at the start of loading:
    axial_strain, radial_strain (mean of strain_x, strain_y), strain_x, strain_y,
    volumetric_strain (-); axial_stress_pa, deviatoric_stress_pa (sigma_a - p_c),
    lateral_stress_pa (mean of the four lateral walls), stress_x_pa, stress_y_pa (Pa);
    wall_stress_pa (R, 6): each wall's stress (Pa) in ``cell.WALL_NAMES`` order;
    inertial_number (-, at the record's mean stress); porosity (-); coordination_number
    (ball-ball contacts per ball, -); time_s (s from the start of loading).
    Scalars: pressure_pa (p_c), strain_rate_per_s, dt_s, steps, mean_diameter_m,
    density_kg_per_m3, particle_count, initial_porosity (at the start of loading).
    """

    axial_strain: np.ndarray
    radial_strain: np.ndarray
    strain_x: np.ndarray
    strain_y: np.ndarray
    volumetric_strain: np.ndarray
    axial_stress_pa: np.ndarray
    deviatoric_stress_pa: np.ndarray
    lateral_stress_pa: np.ndarray
    stress_x_pa: np.ndarray
    stress_y_pa: np.ndarray
    wall_stress_pa: np.ndarray
    inertial_number: np.ndarray
    porosity: np.ndarray
    coordination_number: np.ndarray
    time_s: np.ndarray
    pressure_pa: float
    strain_rate_per_s: float
    dt_s: float
    steps: int
    mean_diameter_m: float
    density_kg_per_m3: float
    particle_count: int
    initial_porosity: float = field(default=math.nan)

    @property
    def lateral_stress_error(self) -> np.ndarray:
        """|sigma_lateral / p_c - 1| (R,): how well the servo holds the confining pressure."""
        return np.abs(self.lateral_stress_pa / self.pressure_pa - 1.0)

    def as_dict(self) -> dict[str, list[float] | float | int]:
        """The curves as plain JSON values."""
        return {
            name: (value.tolist() if isinstance(value, np.ndarray) else value)
            for name, value in self.__dict__.items()
        }


_CURVE_FIELDS = (
    "axial_strain", "radial_strain", "strain_x", "strain_y", "volumetric_strain",
    "axial_stress_pa", "deviatoric_stress_pa", "lateral_stress_pa", "stress_x_pa",
    "stress_y_pa", "wall_stress_pa", "inertial_number", "porosity", "coordination_number",
    "time_s",
)  # fmt: skip


def shear(
    consolidated: ConsolidatedSpecimen,
    effective_modulus_pa: float,
    friction: float,
    stiffness_ratio: float,
    settings: TriaxialSettings,
) -> TriaxialCurves:
    """Axial loading at constant strain rate under servo-held confinement (stage 2 of 3.2.2).

    Raises QuasiStaticError (or warns, ``on_dynamic="warn"``) when the requested strain rate
    gives an inertial number above ``inertial_number_limit`` at p_c, before any step, or when
    a record's inertial number exceeds it.
    """
    p_c = consolidated.pressure_pa
    d_mean = consolidated.mean_diameter_m
    rho = consolidated.density_kg_per_m3
    strain_rate = check_requested_rate(settings, p_c, d_mean, rho)
    lo0, hi0 = consolidated.box_lo, consolidated.box_hi
    extent0 = hi0 - lo0
    axial_speed = 0.5 * strain_rate * extent0[2]
    targets = p_c * face_areas(lo0, hi0)
    targets[list(AXIAL)] = np.nan
    velocity = np.zeros(6)
    velocity[list(AXIAL)] = axial_speed
    sim = build_cell(
        consolidated.position,
        consolidated.radius,
        lo0,
        hi0,
        rho,
        ball_model=LinearContactModel(
            effective_modulus=effective_modulus_pa,
            stiffness_ratio=stiffness_ratio,
            friction=friction,
            normal_damping_ratio=settings.normal_damping_ratio,
            shear_damping_ratio=settings.shear_damping_ratio,
            rolling_friction=settings.rolling_friction,
            rolling_damping_ratio=settings.rolling_damping_ratio,
        ),
        wall_model=wall_model(effective_modulus_pa, stiffness_ratio, settings),
        servo_targets_n=targets,
        wall_velocity=velocity,
        servo_gain_factor=settings.servo_gain_factor,
        servo_max_speed=_servo_speed_caps(lo0, hi0, strain_rate, settings),
        time_step_safety=settings.time_step_safety,
        local_damping=settings.local_damping,
        velocity=consolidated.velocity,
        spin=consolidated.spin,
        dt=consolidated.dt,
    )
    interval = settings.servo_interval_steps
    strain_per_chunk = strain_rate * sim.dt * interval
    record_strain = settings.record_interval(p_c, effective_modulus_pa)
    chunks_per_record = max(1, round(record_strain / strain_per_chunk))
    smoothing = max(1, round(settings.smoothing_strain / (chunks_per_record * strain_per_chunk)))
    watch = PeakWatch(smoothing, settings)
    offset = np.zeros(6)
    records: dict[str, list[float]] = {name: [] for name in _CURVE_FIELDS}
    _record(sim, records, p_c, lo0, hi0, strain_rate, d_mean, rho)
    while True:
        for _ in range(chunks_per_record):
            sim.step(interval)
            _update_servos(sim, p_c, offset, LATERAL, settings.servo_integral_gain)
        _record(sim, records, p_c, lo0, hi0, strain_rate, d_mean, rho)
        if watch.finished(records["axial_strain"][-1], records["deviatoric_stress_pa"][-1]):
            break
    curves = TriaxialCurves(
        **{name: np.asarray(values) for name, values in records.items()},
        pressure_pa=p_c,
        strain_rate_per_s=strain_rate,
        dt_s=sim.dt,
        steps=sim.step_count,
        mean_diameter_m=d_mean,
        density_kg_per_m3=rho,
        particle_count=len(sim.radius),
        initial_porosity=consolidated.porosity,
    )
    _check_quasi_static(float(curves.inertial_number.max()), settings, "measured")
    return curves


def _update_servos(sim: Simulation, p_c: float, offset: np.ndarray, walls, gain: float):
    """Servo targets p_c A - offset for ``walls`` (A the current face areas); the offset (6,) N
    integrates the force error, so that the proportional servo's lag behind a moving wall (its
    force error is speed / gain) is cancelled. Returns the six wall stresses (6,) Pa."""
    lo, hi = box_of(sim)
    areas = face_areas(lo, hi)
    wanted = p_c * areas
    force = wall_forces(sim)
    for k in walls:
        error = force[k] - wanted[k]
        if abs(error) < _INTEGRATE_WITHIN * wanted[k]:  # no wind-up while far from the target
            limit = _OFFSET_LIMIT * wanted[k]
            offset[k] = min(max(offset[k] + gain * error, -limit), limit)
        sim.plane_servo_force[k] = wanted[k] - offset[k]
    return force / areas


def _record(sim, records, p_c, lo0, hi0, strain_rate, d_mean, rho) -> None:
    lo, hi = box_of(sim)
    extent0, extent = hi0 - lo0, hi - lo
    stress = wall_forces(sim) / face_areas(lo, hi)
    strain = (extent0 - extent) / extent0
    sigma_a = 0.5 * (stress[4] + stress[5])
    sigma_x, sigma_y = 0.5 * (stress[0] + stress[1]), 0.5 * (stress[2] + stress[3])
    mean_stress = (sigma_a + sigma_x + sigma_y) / 3.0
    values = {
        "axial_strain": strain[2],
        "radial_strain": 0.5 * (strain[0] + strain[1]),
        "strain_x": strain[0],
        "strain_y": strain[1],
        "volumetric_strain": 1.0 - float(np.prod(extent) / np.prod(extent0)),
        "axial_stress_pa": sigma_a,
        "deviatoric_stress_pa": sigma_a - p_c,
        "lateral_stress_pa": 0.5 * (sigma_x + sigma_y),
        "stress_x_pa": sigma_x,
        "stress_y_pa": sigma_y,
        "wall_stress_pa": stress.tolist(),
        "inertial_number": float(
            inertial_number(strain_rate, d_mean, rho, max(mean_stress, 1e-12 * p_c))
        ),
        "porosity": box_porosity(sim.radius, lo, hi),
        "coordination_number": 2.0 * sim.contact_count() / len(sim.radius),
        "time_s": sim.time,
    }
    for name, value in values.items():
        records[name].append(value if isinstance(value, list) else float(value))


class PeakWatch:
    """Decides when a test is past its peak, one record at a time (O(1) a record).

    Past the peak: the trailing mean of the deviator over ``window`` records has fallen by
    ``post_peak_drop`` below its maximum, at least ``post_peak_strain`` beyond that maximum's
    axial strain; or the axial strain reached ``max_axial_strain``.
    """

    def __init__(self, window: int, settings: TriaxialSettings) -> None:
        self.window = window
        self.settings = settings
        self.recent: deque[float] = deque()
        self.total = 0.0
        self.peak = -math.inf
        self.peak_strain = 0.0

    def finished(self, strain: float, deviator: float) -> bool:
        self.recent.append(deviator)
        self.total += deviator
        if len(self.recent) > self.window:
            self.total -= self.recent.popleft()
        smooth = self.total / len(self.recent)
        if smooth > self.peak:
            self.peak, self.peak_strain = smooth, strain
        s = self.settings
        return bool(
            strain >= s.max_axial_strain
            or (
                self.peak > 0
                and strain - self.peak_strain >= s.post_peak_strain
                and smooth <= (1.0 - s.post_peak_drop) * self.peak
            )
        )


def check_requested_rate(
    settings: TriaxialSettings, pressure_pa: float, mean_diameter_m: float, density: float
) -> float:
    """The axial strain rate (1/s) the settings ask for at p_c; QuasiStaticError (or a warning)
    if its inertial number at p_c is above ``inertial_number_limit``."""
    strain_rate = settings.strain_rate(pressure_pa, mean_diameter_m)
    value = float(inertial_number(strain_rate, mean_diameter_m, density, pressure_pa))
    _check_quasi_static(value, settings, "requested")
    return strain_rate


def _check_quasi_static(value: float, settings: TriaxialSettings, which: str) -> None:
    if value <= settings.inertial_number_limit:
        return
    message = (
        f"{which} inertial number {value:.3g} exceeds the quasi-static limit "
        f"{settings.inertial_number_limit:.3g}: lower inertial_number or strain_rate_per_s"
    )
    if settings.on_dynamic == "raise":
        raise QuasiStaticError(message)
    warnings.warn(message, QuasiStaticWarning, stacklevel=3)
