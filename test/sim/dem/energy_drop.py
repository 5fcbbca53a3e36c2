"""The energy-balance drop shared by the DEM tests: 128 spheres (R = 4-6 mm) released from a
lattice into a box, no local damping; the balance (kinetic + potential + strain + slip +
dashpot - boundary work) should stay at its start within a fraction of what was dissipated."""

from __future__ import annotations

import math

import numpy as np

from dragline_sim.dem.boundaries import box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation

DENSITY = 2500.0  # kg/m^3
R_MIN, R_MAX = 0.004, 0.006  # m


def lattice(n_side: int, layers: int, spacing: float, z0: float, rng) -> np.ndarray:
    grid = np.arange(n_side) * spacing + 0.5 * spacing + 0.001
    position = np.array(
        [[x, y, z0 + k * spacing] for k in range(layers) for y in grid for x in grid]
    )
    position[:, :2] += rng.uniform(-0.001, 0.001, (len(position), 2))
    return position


def drop_balance(model: LinearContactModel, dt: float, duration: float = 0.3):
    """(largest |balance - balance_0| over the run, slip + dashpot work at the end), J."""
    rng = np.random.default_rng(0)
    position = lattice(4, 8, 0.0125, 0.02, rng)
    radius = rng.uniform(R_MIN, R_MAX, len(position))
    sim = Simulation(
        position,
        radius,
        DENSITY,
        ball_model=model,
        planes=box_walls((0, 0, 0), (0.06, 0.06, 0.5)),
        dt=dt,
    )
    start = sim.energies()["balance"]
    chunk = 200
    worst = 0.0
    for _ in range(int(duration / (chunk * sim.dt))):
        sim.step(chunk)
        worst = max(worst, abs(sim.energies()["balance"] - start))
    end = sim.energies()
    return worst, end["slip_work"] + end["dashpot_work"]


def critical_step(kn: float) -> float:
    """sqrt(m_min / k_n) of the drop's smallest sphere (s)."""
    return math.sqrt(4.0 / 3.0 * math.pi * R_MIN**3 * DENSITY / kn)
