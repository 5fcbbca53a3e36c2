"""The specimen: spheres packed by radius expansion in a closed box without gravity.

The thesis's specimens (3.2.2, Figure 3.4) are rectangular vessels of 38 mm x 38 mm x 76 mm
filled in PFC 5.0's FISHTank, which generates by radius expansion to a target porosity. Here
:func:`make_specimen` draws radii from a size distribution (its shape), scales them to the
target porosity in the box and grows them from a random loose start among six rigid walls
(:func:`dragline_sim.dem.packing.expand_to_porosity`), with ``packing_friction`` on the contacts
and no gravity. The walls stay where they are: consolidation to the confining pressure is the
test's first stage (:mod:`dragline_sim.triaxial.loading`).

Assumed: spheres (no rolling resistance, no clumps), no gravity (its stress, rho g H = 2 kPa,
is 0.2 % of the lowest confining pressure), one density for all grains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dragline_sim.dem import size_distribution
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.packing import SettleCriteria, expand_to_porosity
from dragline_sim.triaxial.cell import critical_step
from dragline_sim.triaxial.settings import TriaxialSettings

__all__ = ["Specimen", "box_porosity", "make_specimen", "packing_model"]

# Radius expansion in a fixed number of steps: grown in _GROWTHS equal factors, relaxed for
# _STEPS_PER_GROWTH steps after each and _RELAX_STEPS at the end. No speed criterion: the
# consolidation that follows runs until the wall stresses hold (rattlers of a frictionless
# packing would keep a speed criterion waiting for long).
_GROWTHS = 20
_STEPS_PER_GROWTH = 200
_RELAX_STEPS = 1000


@dataclass(frozen=True)
class Specimen:
    """A packed specimen in its box.

    position: (N, 3) sphere centres, m; radius: (N,) m; box_lo, box_hi: (3,) the walls' box, m
    (z is the axial direction); density_kg_per_m3: grain density; seed: the generator's seed.
    """

    position: np.ndarray
    radius: np.ndarray
    box_lo: np.ndarray
    box_hi: np.ndarray
    density_kg_per_m3: float
    seed: int

    @property
    def particle_count(self) -> int:
        return int(len(self.radius))

    @property
    def mean_diameter_m(self) -> float:
        """Number-mean diameter (m), the d of the inertial number."""
        return 2.0 * float(np.mean(self.radius))

    @property
    def porosity(self) -> float:
        """Void fraction of the box (overlaps neglected: they are below 1 % of a radius)."""
        return box_porosity(self.radius, self.box_lo, self.box_hi)


def box_porosity(radius: np.ndarray, box_lo: np.ndarray, box_hi: np.ndarray) -> float:
    """1 - (sphere volume) / (box volume); radius (N,) m, box corners (3,) m."""
    solid = float(np.sum(4.0 / 3.0 * math.pi * np.asarray(radius) ** 3))
    return 1.0 - solid / float(np.prod(np.asarray(box_hi) - np.asarray(box_lo)))


def packing_model(
    effective_modulus_pa: float, stiffness_ratio: float, settings: TriaxialSettings
) -> LinearContactModel:
    """The contact model of specimen generation and consolidation: the test's stiffness, the
    settings' ``packing_friction`` and dashpots."""
    return LinearContactModel(
        effective_modulus=effective_modulus_pa,
        stiffness_ratio=stiffness_ratio,
        friction=settings.packing_friction,
        normal_damping_ratio=settings.normal_damping_ratio,
        shear_damping_ratio=settings.shear_damping_ratio,
    )


def make_specimen(
    settings: TriaxialSettings,
    effective_modulus_pa: float,
    stiffness_ratio: float = 1.0,
    seed: int = 0,
) -> Specimen:
    """Pack ``settings.particle_count`` spheres in the box by radius expansion (no gravity).

    The radii keep the distribution's shape and are scaled so that the box holds them at
    ``settings.porosity``; the walls (same stiffness as the balls, ``wall_friction``) are fixed.
    Deterministic for a given seed and thread count.
    """
    rng = np.random.default_rng(seed)
    distribution = size_distribution.from_config(settings.size_distribution)
    radii = distribution.sample(settings.particle_count, rng)
    lo = np.zeros(3)
    hi = np.array([settings.width_m, settings.width_m, settings.height_m])
    ball = packing_model(effective_modulus_pa, stiffness_ratio, settings)
    wall = LinearContactModel(
        effective_modulus=effective_modulus_pa,
        stiffness_ratio=stiffness_ratio,
        friction=settings.wall_friction,
    )
    final_radii = radii * (
        (1.0 - settings.porosity) * float(np.prod(hi - lo)) / np.sum(4.0 / 3.0 * math.pi * radii**3)
    ) ** (1.0 / 3.0)
    dt = settings.time_step_safety * critical_step(
        final_radii, settings.particle_density_kg_per_m3, ball, wall
    )
    sim = expand_to_porosity(
        radii,
        lo,
        hi,
        settings.particle_density_kg_per_m3,
        ball,
        settings.porosity,
        wall_model=wall,
        rng=rng,
        growth_steps=_GROWTHS,
        steps_per_growth=_STEPS_PER_GROWTH,
        criteria=SettleCriteria(
            max_speed_m_per_s=math.inf, min_steps=_RELAX_STEPS, check_every=_RELAX_STEPS
        ),
        local_damping=settings.local_damping,
        dt=dt,
    )
    return Specimen(
        position=sim.position.copy(),
        radius=sim.radius.copy(),
        box_lo=lo,
        box_hi=hi,
        density_kg_per_m3=settings.particle_density_kg_per_m3,
        seed=int(seed),
    )
