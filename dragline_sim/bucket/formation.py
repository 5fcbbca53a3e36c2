"""The formation bed: a bin of fixed walls sized from the bucket, filled by gravity deposition
and calibrated to a measured bulk density (thesis 3.3.4, 3.3.5, 3.3.7).

The formation's DEM parameters (Table 3.5 for the Rangal coal measures) come in a
:class:`FormationSpec`; anything done to make a full-scale run affordable is a field of it and so
explicit in every scenario: ``radius_scale`` (particle coarsening) multiplies every radius of the
size distribution, ``stiffness_scale`` multiplies E*.

Bulk-density calibration (3.3.5): the bed's density is measured in three cubes (default 1 m^3)
at the left, middle and right of the bin; the particle density is rescaled by target/measured
and the bed re-settled, until the mean of the three is within the tolerance (default 2 %) of the
target, in at most ``max_iterations`` (default 5) measurements.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from dragline_sim.dem import size_distribution
from dragline_sim.dem.analysis import sphere_box_volume
from dragline_sim.dem.boundaries import box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.insertion import insert_random
from dragline_sim.dem.packing import SettleCriteria, settle
from dragline_sim.errors import ConfigError
from dragline_sim.files import atomic_path

# Table 3.5 (Rangal coal measures, Newlands): the thesis's formation parameters.
RANGAL = {
    "porosity": 0.35,
    "friction": 0.87,
    "effective_modulus_pa": 2.82e9,
    "stiffness_ratio": 1.0,
    "size": {"kind": "uniform", "r_min_m": 0.025, "r_max_m": 0.2},
    "bucket_friction": 0.58,
    "normal_damping_ratio": 0.9,
    "shear_damping_ratio": 0.9,
}


SURFACE_METHOD = "mass_level"  # how Bed.surface_z_m was measured (see surface_height)
SETTLE_LOCAL_DAMPING = 0.3  # PFC-style local damping while a bed comes to rest (see settle_damped)
LANDING_MAX_STEPS = 400_000
COLUMN_ATTEMPTS = 4  # rain-in columns tried, each at 0.7 times the solid fraction of the last


@dataclass(frozen=True)
class FormationSpec:
    """A formation's bulk properties and DEM parameters (SI).

    bulk_density_kg_per_m3: the measured (field) bulk density the bed is calibrated to.
    porosity: the void fraction assumed for the first particle density, rho_p = rho_b/(1 - n).
    size: a size distribution config (``dragline_sim.dem.size_distribution.from_config``).
    radius_scale: coarsening factor applied to every radius (1 = as given).
    effective_modulus_pa, stiffness_ratio, friction, *_damping_ratio: the ball-ball linear model.
    stiffness_scale: multiplies E* (1 = as given; < 1 softens the contacts for a larger dt).
    bucket_friction: bucket-formation (soil-metal) friction, mu_sm.
    rolling_friction, rolling_damping_ratio: type-C rolling resistance mu_r, eta_r of the
        particles (0: none, as in the thesis), on ball-ball and ball-bucket contacts.
    surface_energy: cohesion Gamma (J/m^2), a JKR pull-off attraction (0: none).
    """

    bulk_density_kg_per_m3: float
    porosity: float = RANGAL["porosity"]
    size: dict = field(default_factory=lambda: dict(RANGAL["size"]))
    radius_scale: float = 1.0
    effective_modulus_pa: float = RANGAL["effective_modulus_pa"]
    stiffness_scale: float = 1.0
    stiffness_ratio: float = RANGAL["stiffness_ratio"]
    friction: float = RANGAL["friction"]
    normal_damping_ratio: float = RANGAL["normal_damping_ratio"]
    shear_damping_ratio: float = RANGAL["shear_damping_ratio"]
    bucket_friction: float = RANGAL["bucket_friction"]
    rolling_friction: float = 0.0
    rolling_damping_ratio: float = 0.0
    surface_energy: float = 0.0

    def __post_init__(self) -> None:
        for name in ("bulk_density_kg_per_m3", "radius_scale", "stiffness_scale"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ConfigError(f"formation {name} must be positive and finite, got {value}")
        if not 0.0 < self.porosity < 1.0:
            raise ConfigError(f"formation porosity must lie in (0, 1), got {self.porosity}")
        self.distribution()  # validates the size config
        self.ball_model()  # validates the contact parameters
        self.bucket_model()

    def distribution(self) -> size_distribution.RadiusDistribution:
        """The size distribution with ``radius_scale`` applied."""
        config = dict(self.size)
        s = self.radius_scale
        for key in ("r_min_m", "r_max_m", "characteristic_size_m", "d_min_m", "d_max_m"):
            if key in config:
                config[key] = float(config[key]) * s
        if "radii_m" in config:
            config["radii_m"] = [float(r) * s for r in config["radii_m"]]
        return size_distribution.from_config(config)

    @property
    def initial_particle_density(self) -> float:
        """rho_p = rho_b / (1 - porosity), kg/m^3: the first guess of the calibration."""
        return self.bulk_density_kg_per_m3 / (1.0 - self.porosity)

    def ball_model(self) -> LinearContactModel:
        return LinearContactModel(
            effective_modulus=self.effective_modulus_pa * self.stiffness_scale,
            stiffness_ratio=self.stiffness_ratio,
            friction=self.friction,
            normal_damping_ratio=self.normal_damping_ratio,
            shear_damping_ratio=self.shear_damping_ratio,
            rolling_friction=self.rolling_friction,
            rolling_damping_ratio=self.rolling_damping_ratio,
            surface_energy=self.surface_energy,
        )

    def bucket_model(self) -> LinearContactModel:
        """Ball-bucket contacts: the formation's stiffness and damping, soil-metal friction."""
        return replace(self.ball_model(), friction=self.bucket_friction)

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class BinSpec:
    """Bin size in multiples of the bucket (3.3.7: at least ten bucket lengths long, three
    bucket widths wide, material at least twice the bucket height deep)."""

    length_in_bucket_lengths: float = 10.0
    width_in_bucket_widths: float = 3.0
    depth_in_bucket_heights: float = 2.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (value > 0 and math.isfinite(value)):
                raise ConfigError(f"bin {name} must be positive, got {value}")
        if self.width_in_bucket_widths < 1.0:
            raise ConfigError("the bin must be wider than the bucket (width_in_bucket_widths >= 1)")

    def box(self, bucket_length_m: float, bucket_width_m: float, bucket_height_m: float):
        """(lo (3,), hi (3,)) of the material: x along the drag from 0, y centred, z up from 0."""
        length = self.length_in_bucket_lengths * bucket_length_m
        width = self.width_in_bucket_widths * bucket_width_m
        depth = self.depth_in_bucket_heights * bucket_height_m
        return np.array([0.0, -0.5 * width, 0.0]), np.array([length, 0.5 * width, depth])


def _save_npz(path: str | Path, **arrays) -> Path:
    """Write ``arrays`` to ``path`` through a temporary file, so a kill never leaves half a file."""
    path = Path(path)
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)
    return path


def _bed_simulation(spec, position, radius, density, lo, hi, threads, velocity=None):
    """The bed in its bin (floor and four walls), as deposition and calibration step it."""
    return Simulation(
        position,
        radius,
        density,
        ball_model=spec.ball_model(),
        velocity=velocity,
        planes=box_walls(lo, hi),
        threads=threads,
    )


@dataclass(frozen=True)
class CalibrationStep:
    """One measurement of the bulk-density calibration."""

    particle_density_kg_per_m3: float
    region_densities_kg_per_m3: tuple[float, float, float]

    @property
    def bulk_density_kg_per_m3(self) -> float:
        return float(np.mean(self.region_densities_kg_per_m3))


@dataclass
class Bed:
    """A settled, calibrated bed: particle state and how it was made."""

    position: np.ndarray  # (N, 3) m
    velocity: np.ndarray  # (N, 3) m/s
    radius: np.ndarray  # (N,) m
    particle_density_kg_per_m3: float
    bin_lo: np.ndarray  # (3,) m
    bin_hi: np.ndarray  # (3,) m: hi[2] is the bin wall height, not the bed surface
    surface_z_m: float
    calibration: list[CalibrationStep]
    settle_steps: int

    @property
    def mass(self) -> np.ndarray:
        return self.particle_density_kg_per_m3 * 4.0 / 3.0 * math.pi * self.radius**3

    def save(self, path: str | Path) -> Path:
        return _save_npz(
            path,
            position=self.position,
            velocity=self.velocity,
            radius=self.radius,
            particle_density=self.particle_density_kg_per_m3,
            bin_lo=self.bin_lo,
            bin_hi=self.bin_hi,
            surface_z=self.surface_z_m,
            surface_method=SURFACE_METHOD,
            calibration=np.array(
                [
                    [c.particle_density_kg_per_m3, *c.region_densities_kg_per_m3]
                    for c in self.calibration
                ]
            ).reshape(-1, 4),
            settle_steps=self.settle_steps,
        )

    @classmethod
    def load(cls, path: str | Path) -> Bed:
        """Read a saved bed; one saved before the surface level was defined as it is now (by
        the envelope of the particle tops) gets its surface measured again."""
        with np.load(path) as data:
            surface = float(data["surface_z"])
            if "surface_method" not in data.files or str(data["surface_method"]) != SURFACE_METHOD:
                radius = data["radius"]
                surface = surface_height(
                    data["position"], radius, data["bin_lo"], data["bin_hi"], 2.0 * radius.max()
                )
            return cls(
                position=data["position"],
                velocity=data["velocity"],
                radius=data["radius"],
                particle_density_kg_per_m3=float(data["particle_density"]),
                bin_lo=data["bin_lo"],
                bin_hi=data["bin_hi"],
                surface_z_m=surface,
                calibration=[
                    CalibrationStep(float(row[0]), tuple(float(v) for v in row[1:]))
                    for row in data["calibration"]
                ],
                settle_steps=int(data["settle_steps"]),
            )


def surface_height(position: np.ndarray, radius: np.ndarray, lo, hi, margin_m: float) -> float:
    """The bed's free-surface level (m), away from the walls (``margin_m`` from each side):
    z_c + (solid volume above z_c per unit floor area) / phi_bulk, with z_c a plane inside
    the bed (a quarter of its depth up) and phi_bulk the solid fraction between z_c and three
    quarters of the depth. That is the height the material would reach at its own bulk
    fraction, the half-fraction point of its top, as a surveyor's mean ground level.

    Unlike the envelope of the particle tops it does not rise with the particle size (the
    envelope of spheres 1.2 m across stands about half a diameter above the level), and the
    ordered layers at the floor do not enter it.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    position, radius = np.asarray(position, float), np.asarray(radius, float)
    if len(radius) == 0:
        return float(lo[2])
    top = float((position[:, 2] + radius).max())
    inner_lo = np.array([lo[0] + margin_m, lo[1] + margin_m, lo[2]])
    inner_hi = np.array([hi[0] - margin_m, hi[1] - margin_m, top])
    if np.any(inner_hi[:2] <= inner_lo[:2]):  # a bin too small for the margin: use all of it
        inner_lo[:2], inner_hi[:2] = lo[:2], hi[:2]
    area = float(np.prod(inner_hi[:2] - inner_lo[:2]))

    def solid(z_lo: float, z_hi: float) -> float:
        box_lo, box_hi = inner_lo.copy(), inner_hi.copy()
        box_lo[2], box_hi[2] = z_lo, z_hi
        return float(sphere_box_volume(position, radius, box_lo, box_hi).sum())

    level = solid(lo[2], top) / area / 0.6  # depth, with a first guess of phi_bulk
    for _ in range(3):
        z_c, z_core = lo[2] + 0.25 * level, lo[2] + 0.75 * level
        phi = solid(z_c, z_core) / (area * (z_core - z_c))
        level = z_c - lo[2] + solid(z_c, top) / (area * phi)
    return float(lo[2] + level)


def calibration_regions(lo, hi, surface_z: float, side_m: float) -> list[tuple]:
    """Three cubes of side ``side_m`` at the left, middle and right of the bin (1/6, 1/2, 5/6
    of its length), centred across the width and at half the bed depth."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    half = 0.5 * side_m
    zc = lo[2] + 0.5 * (surface_z - lo[2])
    yc = 0.5 * (lo[1] + hi[1])
    if surface_z - lo[2] < side_m or hi[1] - lo[1] < side_m:
        raise ConfigError(
            f"calibration cubes of {side_m} m do not fit a bed {surface_z - lo[2]:.2f} m deep "
            f"and {hi[1] - lo[1]:.2f} m wide; pass a smaller calibration_region_m"
        )
    regions = []
    for fraction in (1 / 6, 1 / 2, 5 / 6):
        xc = lo[0] + fraction * (hi[0] - lo[0])
        centre = np.array([xc, yc, zc])
        regions.append((centre - half, centre + half))
    return regions


def region_density(position, radius, mass, region) -> float:
    """Mass density (kg/m^3) in an axis-aligned box, partial spheres counted by volume."""
    lo, hi = region
    inside = sphere_box_volume(position, radius, lo, hi)
    volume = 4.0 / 3.0 * math.pi * radius**3
    return float(np.sum(mass * inside / volume) / np.prod(np.asarray(hi) - np.asarray(lo)))


def particle_count(spec: FormationSpec, lo, hi) -> int:
    """Particles that fill the bin's material volume at the spec's porosity."""
    volume = float(np.prod(np.asarray(hi) - np.asarray(lo)))
    return size_distribution.particle_count_for_volume(
        spec.distribution(), volume, 1.0 - spec.porosity
    )


@dataclass
class Packing:
    """A bed deposited by gravity, before its bulk-density calibration. The packing hardly
    depends on the particle density, so one packing serves every density of a formation
    (calibration rescales the density and re-settles)."""

    position: np.ndarray  # (N, 3) m
    velocity: np.ndarray  # (N, 3) m/s
    radius: np.ndarray  # (N,) m
    particle_density_kg_per_m3: float
    steps: int

    def save(self, path: str | Path) -> Path:
        return _save_npz(
            path,
            position=self.position,
            velocity=self.velocity,
            radius=self.radius,
            particle_density=self.particle_density_kg_per_m3,
            steps=self.steps,
        )

    @classmethod
    def load(cls, path: str | Path) -> Packing:
        with np.load(path) as d:
            return cls(
                d["position"],
                d["velocity"],
                d["radius"],
                float(d["particle_density"]),
                int(d["steps"]),
            )


SETTLE_MAX_TIME_S = 30.0  # simulated seconds a bed may take to come to rest


def _criteria(settle_speed_m_per_s: float, dt: float) -> SettleCriteria:
    """At rest when 99 % of the particles are slower than the settle speed (a few spheres
    rolling on the surface would keep the maximum up for ever); given up after 400,000 steps
    or SETTLE_MAX_TIME_S of simulated time, whichever is longer (a wide size range, 2.5-50 cm,
    has a small time step and fines rattling in the pores of the large spheres for a while)."""
    return SettleCriteria(
        max_speed_m_per_s=settle_speed_m_per_s,
        check_every=500,
        min_steps=2000,
        max_steps=max(400_000, math.ceil(SETTLE_MAX_TIME_S / dt)),
        speed_quantile=0.99,
    )


def deposit(
    spec: FormationSpec,
    lo,
    hi,
    *,
    seed: int = 0,
    settle_speed_m_per_s: float = 0.05,
    threads: int | None = None,
    progress: bool = False,
) -> Packing:
    """Rain the formation's particles into the bin [lo, hi] and let them settle under gravity,
    at the spec's first particle density (rho_b / (1 - porosity))."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    radii = spec.distribution().sample(particle_count(spec, lo, hi), rng)
    density = spec.initial_particle_density
    top = hi.copy()  # rained in from a column at a loose solid fraction of 0.25
    area = float((hi[0] - lo[0]) * (hi[1] - lo[1]))
    solid = float(np.sum(4.0 / 3.0 * math.pi * radii**3))
    fraction = 0.25
    for attempt in range(COLUMN_ATTEMPTS):
        top[2] = lo[2] + max(solid / (fraction * area), hi[2])
        try:
            position = insert_random(radii, lo, top, rng)
            break
        except ConfigError:
            # few spheres large against the bin (a coarse fragmentation) jam random insertion
            # below 0.25: rain them from a looser, taller column
            if attempt == COLUMN_ATTEMPTS - 1:
                raise
            fraction *= 0.7
    sim = _bed_simulation(spec, position, radii, density, lo, hi, threads)
    landed = 2.0 * settle_speed_m_per_s  # most of the bed at rest: the fall is over
    while sim.step_count < LANDING_MAX_STEPS:
        sim.step(500)
        if np.median(np.linalg.norm(sim.velocity, axis=1)) < landed and sim.step_count >= 2000:
            break
    else:
        raise ConfigError(
            f"the bed did not land within {LANDING_MAX_STEPS} steps; check the "
            "stiffness and time step"
        )
    steps = sim.step_count + settle_damped(sim, _criteria(settle_speed_m_per_s, sim.dt), progress)
    return Packing(sim.position.copy(), sim.velocity.copy(), sim.radius.copy(), density, steps)


def settle_damped(sim: Simulation, criteria: SettleCriteria, progress: bool = False) -> int:
    """Settle with local damping ``SETTLE_LOCAL_DAMPING``, then switch it back off (the drag
    runs without). Without it a polydisperse bed never comes to rest: small spheres roll
    without slip in the pores of large ones, and nothing in the linear model (no rolling
    resistance) dissipates that motion. Returns the steps taken."""
    previous = sim.local_damping
    sim.local_damping = SETTLE_LOCAL_DAMPING
    try:
        return settle(sim, criteria, progress)
    finally:
        sim.local_damping = previous


def build_bed(
    spec: FormationSpec,
    lo,
    hi,
    *,
    seed: int = 0,
    packing: Packing | None = None,
    calibration_region_m: float = 1.0,
    tolerance: float = 0.02,
    max_iterations: int = 5,
    settle_speed_m_per_s: float = 0.05,
    threads: int | None = None,
    progress: bool = False,
    log=None,
) -> Bed:
    """Deposit the formation into the bin [lo, hi] by gravity (or start from ``packing``, a
    deposit of the same particles), then calibrate its bulk density.

    Raises ConfigError when the density does not come within ``tolerance`` in
    ``max_iterations`` measurements.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if packing is None:
        packing = deposit(
            spec,
            lo,
            hi,
            seed=seed,
            settle_speed_m_per_s=settle_speed_m_per_s,
            threads=threads,
            progress=progress,
        )
    density = packing.particle_density_kg_per_m3
    radii = packing.radius
    sim = _bed_simulation(spec, packing.position, radii, density, lo, hi, threads, packing.velocity)
    steps = packing.steps
    history: list[CalibrationStep] = []
    target = spec.bulk_density_kg_per_m3
    for iteration in range(max_iterations):
        surface = surface_height(sim.position, sim.radius, lo, hi, 2.0 * radii.max())
        regions = calibration_regions(lo, hi, surface, calibration_region_m)
        measured = tuple(region_density(sim.position, sim.radius, sim.mass, r) for r in regions)
        step = CalibrationStep(density, measured)
        history.append(step)
        if log:
            log(
                f"calibration {iteration + 1}: particle density {density:.1f} kg/m^3 -> bulk "
                f"{step.bulk_density_kg_per_m3:.1f} kg/m^3 (target {target:.1f})"
            )
        if abs(step.bulk_density_kg_per_m3 / target - 1.0) <= tolerance:
            break
        if iteration == max_iterations - 1:
            raise ConfigError(
                f"bulk density {step.bulk_density_kg_per_m3:.1f} kg/m^3 not within "
                f"{tolerance:.0%} of {target:.1f} after {max_iterations} iterations; raise "
                "max_iterations, enlarge calibration_region_m (fewer partial particles), or "
                "check the porosity"
            )
        density *= target / step.bulk_density_kg_per_m3
        # the same packing with the new particle density, re-settled under its new weight
        sim = _bed_simulation(
            spec, sim.position, sim.radius, density, lo, hi, threads, sim.velocity
        )
        steps += settle_damped(sim, _criteria(settle_speed_m_per_s, sim.dt), progress)
    surface = surface_height(sim.position, sim.radius, lo, hi, 2.0 * radii.max())
    return Bed(
        position=sim.position.copy(),
        velocity=sim.velocity.copy(),
        radius=sim.radius.copy(),
        particle_density_kg_per_m3=density,
        bin_lo=lo,
        bin_hi=hi,
        surface_z_m=surface,
        calibration=history,
        settle_steps=steps,
    )
