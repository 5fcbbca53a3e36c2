"""Bed generation: radius expansion reaches the target porosity; deposition comes to rest.

References: the porosity of a closed box is computed from the sphere volumes directly (exact),
and the settled bed's wall forces are checked against the bed's weight (statics).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dragline_sim.dem.analysis import contact_pairs
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.packing import (
    SettleCriteria,
    deposit_by_gravity,
    expand_to_porosity,
    porosity_in_box,
)
from dragline_sim.dem.size_distribution import UniformRadius
from dragline_sim.errors import ConfigError

MODEL = LinearContactModel(
    normal_stiffness=2e4, shear_stiffness=6e3, friction=0.3, normal_damping_ratio=0.4,
    shear_damping_ratio=0.4,
)  # fmt: skip


def test_radius_expansion_reaches_target_porosity() -> None:
    rng = np.random.default_rng(3)
    radii = UniformRadius(0.003, 0.004).sample(300, rng)
    lo, hi = np.zeros(3), np.full(3, 0.05)
    sim = expand_to_porosity(
        radii, lo, hi, 2500.0, MODEL, target_porosity=0.45, rng=rng,
        criteria=SettleCriteria(max_speed_m_per_s=0.05, check_every=200, min_steps=200),
        threads=1,
    )  # fmt: skip
    assert porosity_in_box(sim, lo, hi) == pytest.approx(0.45, abs=1e-9)
    # the size distribution's shape is kept (radii scaled as a whole)
    ratio = sim.radius / radii
    assert np.allclose(ratio, ratio[0])
    # and the packing is not crushed: mean overlap under 5 % of the mean radius
    i, j = contact_pairs(sim.position, sim.radius).T
    gap = np.linalg.norm(sim.position[i] - sim.position[j], axis=1)
    overlap = sim.radius[i] + sim.radius[j] - gap
    assert overlap.mean() < 0.05 * sim.radius.mean()
    assert np.all(sim.position >= lo) and np.all(sim.position <= hi)


def test_gravity_deposition_settles_and_walls_carry_the_weight() -> None:
    radii = np.full(250, 0.004)
    sim = deposit_by_gravity(
        radii, (0, 0, 0), (0.05, 0.05, 0.1), 2500.0, MODEL,
        criteria=SettleCriteria(max_speed_m_per_s=0.02, check_every=500), threads=1,
    )  # fmt: skip
    assert sim.max_speed() < 0.02
    weight = float(sim.mass.sum()) * 9.81
    walls = sim.boundary_forces()
    # statics: floor and side walls (by friction: a narrow silo) together carry the weight
    vertical = sum(force[2] for force, _moment in walls.values())
    assert vertical == pytest.approx(-weight, rel=0.01)
    assert walls["min_z"][0][2] < -0.5 * weight
    solid = float(np.sum(4 / 3 * math.pi * radii**3))
    top = np.quantile(sim.position[:, 2] + sim.radius, 0.95)
    assert 0.45 < solid / (0.05 * 0.05 * top) < 0.7


def test_bad_targets_are_rejected() -> None:
    with pytest.raises(ConfigError, match="target_porosity"):
        expand_to_porosity(np.full(10, 0.01), np.zeros(3), np.ones(3), 2500.0, MODEL, 1.2)
