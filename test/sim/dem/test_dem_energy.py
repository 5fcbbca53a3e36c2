"""Energy bookkeeping of the engine (thesis eq. 3.15-3.18) against the first law.

Reference: with no external work, kinetic + rotational + potential + strain energy plus the
cumulative slip and dashpot work (``energies()['balance']``) is constant; velocity Verlet keeps
the conservative part to a bounded O(dt^2) error, so any secular change is a bookkeeping error.

Drift is normalised by the energy that can move about (kinetic + rotational + strain at the
start), not by the total with gravitational potential, which is ~500 times larger here and would
make any drift look small.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from energy_drop import drop_balance, lattice

from dragline_sim.dem.boundaries import box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation

DENSITY = 2500.0  # kg/m^3
KN = 1.0e4  # N/m
R_MIN, R_MAX = 0.004, 0.006  # m
CRITICAL_STEP = math.sqrt(4.0 / 3.0 * math.pi * R_MIN**3 * DENSITY / KN)  # sqrt(m_min / k_n)
BOX = 0.08  # m, square floor side


pytestmark = pytest.mark.usefixtures("one_numba_thread")


@pytest.fixture(scope="module")
def settled_packing() -> tuple[np.ndarray, np.ndarray]:
    """432 polydisperse spheres settled under gravity in an open box (frictionless, damped, so
    that the packing is in equilibrium without any shear-spring history)."""
    rng = np.random.default_rng(0)
    position = lattice(6, 12, 0.0125, 0.007, rng)
    radius = rng.uniform(R_MIN, R_MAX, len(position))
    model = LinearContactModel(
        normal_stiffness=KN, shear_stiffness=0.0, friction=0.0, normal_damping_ratio=0.5
    )
    sim = Simulation(
        position,
        radius,
        DENSITY,
        ball_model=model,
        planes=box_walls((0, 0, 0), (BOX, BOX, 0.5)),
        dt=0.2 * CRITICAL_STEP,
        local_damping=0.7,
    )
    sim.step(30_000)
    assert sim.max_speed() < 0.1
    return sim.position.copy(), sim.radius.copy()


@pytest.mark.parametrize(
    "friction", [pytest.param(0.0, id="frictionless"), 0.5, pytest.param(math.inf, id="no_limit")]
)
def test_total_energy_is_conserved_without_damping(settled_packing, friction: float) -> None:
    """No damping; 10^4 steps of a settled packing given random velocities (KE ~ 1/4 of the
    movable energy): |balance - balance_0| < 0.1 % of (KE + rotational + strain)_0.

    friction = inf (no Coulomb limit) is the case the brief names; 0 (no shear spring) and 0.5
    (slip work must take up what sliding dissipates) check the other terms.
    """
    position, radius = settled_packing
    rng = np.random.default_rng(1)
    shear = 0.0 if friction == 0.0 else None
    model = LinearContactModel(normal_stiffness=KN, shear_stiffness=shear, friction=friction)
    sim = Simulation(
        position,
        radius,
        DENSITY,
        ball_model=model,
        velocity=rng.normal(0.0, 0.01, position.shape),
        planes=box_walls((0, 0, 0), (BOX, BOX, 0.5)),
        dt=0.05 * CRITICAL_STEP,
    )
    start = sim.energies()
    movable = start["kinetic"] + start["rotational"] + start["strain"]
    drift = []
    for _ in range(100):
        sim.step(100)
        drift.append(sim.energies()["balance"] - start["balance"])
    worst = max(abs(d) for d in drift) / movable
    assert sim.energies()["boundary_work"] == 0.0
    assert worst < 1e-3, f"energy drift {worst:.3%} of the movable energy"


def _drop(dt_fraction: float, duration: float = 0.3) -> tuple[float, float]:
    """128 spheres dropped into a box, damped and frictional, no local damping (energy_drop).

    Returns (largest |balance - balance_0| over the run, energy dissipated by slip + dashpots).
    """
    model = LinearContactModel(
        normal_stiffness=KN, friction=0.5, normal_damping_ratio=0.3, shear_damping_ratio=0.3
    )
    return drop_balance(model, dt_fraction * CRITICAL_STEP, duration)


@pytest.mark.parametrize("dt_fraction", [0.1, 0.02])
def test_energy_balance_with_damping_and_friction(dt_fraction: float) -> None:
    """Spheres dropped into a box come to rest: the balance holds within 1 % of the energy the
    dashpots and sliding dissipated, at the default step (0.1 sqrt(m/k)) and a 5x finer one.
    (At 0.2 sqrt(m/k) the integrator itself errs by about 1.4 %: measured, see docs.)"""
    worst, dissipated = _drop(dt_fraction)
    assert dissipated > 0.05  # J: most of the ~0.08 J of potential energy released
    assert worst < 0.01 * dissipated, f"balance off by {worst / dissipated:.2%} of dissipation"
