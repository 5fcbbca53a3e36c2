"""Cohesion: a JKR pull-off attraction F_c = 1.5 pi Gamma R* on contacts in overlap.

References, independent of the engine:
- JKR (Johnson, Kendall & Roberts 1971): the force that pulls a sphere off a flat is
  1.5 pi Gamma R; a sphere hanging under a ceiling stays if its weight is below that, falls if
  above (bracketed at +-3 %);
- statics: two spheres held by cohesion alone rest at the overlap F_c / k_n;
- energy: the attraction's potential -F_c overlap is part of the strain energy, so the
  engine's balance still closes;
- a cohesive pile stands steeper than a dry one (the trend, e.g. Mitarai & Nori 2006).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from energy_drop import critical_step, drop_balance

from dragline_sim.dem.boundaries import Plane, box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.errors import ConfigError

DENSITY = 2500.0
G = 9.81

pytestmark = pytest.mark.usefixtures("one_numba_thread")


def _hanging_sphere(weight_to_pull_off: float) -> float:
    """A sphere at rest under a ceiling, barely touching (a hundredth of its no-load overlap),
    with gravity; returns how far (m) it has dropped after 0.2 s. It is drawn up into contact
    if the pull-off force exceeds its weight, and falls if not."""
    radius, kn = 0.01, 1.0e4
    mass = 4.0 / 3.0 * math.pi * radius**3 * DENSITY
    gamma = mass * G / weight_to_pull_off / (1.5 * math.pi * radius)
    model = LinearContactModel(
        normal_stiffness=kn, friction=0.5, normal_damping_ratio=0.7, surface_energy=gamma
    )
    assert model.pull_off_force(radius) * weight_to_pull_off == pytest.approx(mass * G)
    no_load = model.pull_off_force(radius) / kn
    overlap = 0.01 * no_load
    start = -(radius - overlap)
    sim = Simulation(
        [[0.0, 0.0, start]],
        radius,
        DENSITY,
        ball_model=model,
        planes=[Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, -1.0), name="ceiling")],
        dt=0.05 * math.sqrt(mass / kn),
    )
    sim.step(int(0.2 / sim.dt))
    return start - float(sim.position[0, 2])


def test_sphere_hangs_below_and_falls_above_the_jkr_pull_off_force() -> None:
    assert _hanging_sphere(0.97) < 0.0  # held: drawn up to its loaded overlap
    assert _hanging_sphere(1.03) > 0.05  # pulled off: it fell freely for most of 0.2 s


def test_two_spheres_rest_at_the_cohesive_overlap() -> None:
    radius, kn = 0.01, 1.0e4
    model = LinearContactModel(
        normal_stiffness=kn, friction=0.5, normal_damping_ratio=0.5, surface_energy=2.0
    )
    mass = 4.0 / 3.0 * math.pi * radius**3 * DENSITY
    sim = Simulation(
        [[0.0, 0.0, 0.0], [2.0 * radius - 1e-6, 0.0, 0.0]],
        radius,
        DENSITY,
        ball_model=model,
        gravity=(0.0, 0.0, 0.0),
        dt=0.05 * math.sqrt(mass / kn),
    )
    sim.step(20000)
    overlap = 2.0 * radius - float(np.linalg.norm(sim.position[1] - sim.position[0]))
    assert overlap == pytest.approx(model.pull_off_force(radius, radius) / kn, rel=1e-3)
    np.testing.assert_allclose(sim.position.mean(axis=0), [radius - 0.5e-6, 0, 0], atol=1e-12)


def _pile_height(gamma: float) -> float:
    """A column of 360 spheres (R = 4-5 mm) released on a floor; the pile's height (m)."""
    rng = np.random.default_rng(3)
    spacing = 2.05 * 0.005
    grid = np.array([(i, j, k) for k in range(40) for j in range(3) for i in range(3)], float)
    position = (grid - [1.0, 1.0, 0.0]) * spacing + [0.0, 0.0, 0.006]
    position[:, :2] += rng.uniform(-1e-4, 1e-4, (len(position), 2))
    model = LinearContactModel(
        normal_stiffness=2.0e3,
        friction=0.5,
        normal_damping_ratio=0.5,
        shear_damping_ratio=0.5,
        surface_energy=gamma,
    )
    sim = Simulation(
        position,
        rng.uniform(0.004, 0.005, len(position)),
        DENSITY,
        ball_model=model,
        planes=box_walls((-0.2, -0.2, 0.0), (0.2, 0.2, 1.0)),
    )
    for _ in range(40):
        sim.step(2000)
        if sim.max_speed() < 0.005 and sim.time > 0.5:
            break
    return float((sim.position[:, 2] + sim.radius).max())


def test_a_cohesive_pile_stands_taller() -> None:
    """Bond number F_c / (m g) about 5 at Gamma = 5 J/m^2 (measured: 10 mm dry, 17 mm)."""
    dry, wet = _pile_height(0.0), _pile_height(5.0)
    assert wet > 1.5 * dry, f"pile {dry * 1e3:.0f} mm dry, {wet * 1e3:.0f} mm cohesive"


def test_energy_balance_closes_with_cohesion() -> None:
    model = LinearContactModel(
        normal_stiffness=1.0e4,
        friction=0.5,
        normal_damping_ratio=0.3,
        shear_damping_ratio=0.3,
        surface_energy=1.0,
    )
    worst, dissipated = drop_balance(model, 0.05 * critical_step(1.0e4))
    assert dissipated > 0.0
    assert worst < 0.01 * dissipated, f"balance off by {worst / dissipated:.2%} of dissipation"


@pytest.mark.parametrize("bad", [-1.0, math.inf, math.nan])
def test_invalid_surface_energy_is_refused(bad: float) -> None:
    with pytest.raises(ConfigError, match="surface_energy"):
        LinearContactModel(normal_stiffness=1e4, surface_energy=bad)
