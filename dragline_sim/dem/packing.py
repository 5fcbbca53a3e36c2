"""Particle generation: a bed of spheres by gravity deposition or by radius expansion.

Both start from random non-overlapping centres (:func:`dragline_sim.dem.insertion.insert_random`)
and run the engine; both return the settled :class:`~dragline_sim.dem.engine.Simulation` so a
caller can keep stepping it, save a checkpoint, or take ``position``/``radius`` to start a new run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dragline_sim.dem.boundaries import Plane, box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.insertion import insert_random
from dragline_sim.errors import ConfigError


@dataclass(frozen=True)
class SettleCriteria:
    """When a bed counts as settled: max speed below ``max_speed_m_per_s`` (checked every
    ``check_every`` steps, after at least ``min_steps``), or give up after ``max_steps``.
    ``speed_quantile`` < 1 checks that quantile of the particle speeds instead of the maximum,
    for beds where a few spheres roll on for ever (a sphere rolling without slip on a surface
    feels no force that any damping could act on)."""

    max_speed_m_per_s: float = 0.02
    check_every: int = 500
    min_steps: int = 2000
    max_steps: int = 400_000
    speed_quantile: float = 1.0

    def speed(self, sim: Simulation) -> float:
        """The speed (m/s) the criterion checks: the maximum, or the chosen quantile."""
        if self.speed_quantile >= 1.0 or len(sim.radius) == 0:
            return sim.max_speed()
        return float(np.quantile(np.linalg.norm(sim.velocity, axis=1), self.speed_quantile))


def settle(sim: Simulation, criteria: SettleCriteria = SettleCriteria(), progress: bool = False):
    """Step until the criteria hold; returns the number of steps taken."""
    from tqdm import tqdm

    steps = 0
    with tqdm(total=criteria.max_steps, desc="settle", unit="step", disable=not progress) as bar:
        while steps < criteria.max_steps:
            sim.step(criteria.check_every)
            steps += criteria.check_every
            bar.update(criteria.check_every)
            speed = criteria.speed(sim)
            bar.set_postfix(speed=f"{speed:.3g} m/s")
            if steps >= criteria.min_steps and speed < criteria.max_speed_m_per_s:
                return steps
    raise ConfigError(
        f"bed did not settle within {criteria.max_steps} steps (speed {criteria.speed(sim):.3g} "
        "m/s); raise max_steps, add damping, or loosen max_speed_m_per_s"
    )


def deposit_by_gravity(
    radii: np.ndarray,
    box_lo,
    box_hi,
    density: float,
    ball_model: LinearContactModel,
    *,
    wall_model: LinearContactModel | None = None,
    fill_height: float | None = None,
    rng: np.random.Generator | None = None,
    criteria: SettleCriteria = SettleCriteria(),
    progress: bool = False,
    **simulation_options,
) -> Simulation:
    """Rain spheres into a box open at the top and let them settle under gravity.

    radii (N,) m; box_lo/box_hi (3,) m give the container's floor and sides; the spheres start
    at random in [box_lo, box_hi] with the box's top raised to ``fill_height`` (m above the floor;
    default: high enough for a loose 0.25 solid fraction).
    """
    rng = rng or np.random.default_rng(0)
    lo = np.asarray(box_lo, dtype=float)
    hi = np.asarray(box_hi, dtype=float).copy()
    if fill_height is None:
        solid = float(np.sum(4.0 / 3.0 * math.pi * np.asarray(radii) ** 3))
        area = float((hi[0] - lo[0]) * (hi[1] - lo[1]))
        fill_height = max(solid / (0.25 * area), hi[2] - lo[2])
    hi[2] = lo[2] + fill_height
    position = insert_random(np.asarray(radii, dtype=float), lo, hi, rng)
    sim = Simulation(
        position,
        radii,
        density,
        ball_model=ball_model,
        wall_model=wall_model,
        planes=box_walls(lo, hi, model=wall_model),
        **simulation_options,
    )
    settle(sim, criteria, progress)
    return sim


def expand_to_porosity(
    radii: np.ndarray,
    box_lo,
    box_hi,
    density: float,
    ball_model: LinearContactModel,
    target_porosity: float,
    *,
    wall_model: LinearContactModel | None = None,
    rng: np.random.Generator | None = None,
    growth_steps: int = 20,
    steps_per_growth: int = 400,
    criteria: SettleCriteria = SettleCriteria(),
    progress: bool = False,
    **simulation_options,
) -> Simulation:
    """Radius expansion in a closed box (no gravity) to ``target_porosity`` (void fraction).

    The spheres are placed small at random, then grown in ``growth_steps`` equal factors to the
    size that gives the target solid fraction in the box, relaxing between growths. The size
    distribution's shape is kept; ``radii`` set it and are scaled as a whole.
    """
    if not 0.0 < target_porosity < 1.0:
        raise ConfigError(f"target_porosity must lie in (0, 1), got {target_porosity}")
    rng = rng or np.random.default_rng(0)
    lo = np.asarray(box_lo, dtype=float)
    hi = np.asarray(box_hi, dtype=float)
    radii = np.asarray(radii, dtype=float)
    box_volume = float(np.prod(hi - lo))
    solid = float(np.sum(4.0 / 3.0 * math.pi * radii**3))
    final_scale = ((1.0 - target_porosity) * box_volume / solid) ** (1.0 / 3.0)
    start_fraction = 0.2
    start_scale = (start_fraction * box_volume / solid) ** (1.0 / 3.0)
    if start_scale >= final_scale:
        start_scale = final_scale
    position = insert_random(radii * start_scale, lo, hi, rng)
    simulation_options.setdefault("gravity", (0.0, 0.0, 0.0))
    # the time step must suit the final, largest size
    probe = Simulation(
        position[:1],
        radii[:1] * final_scale,
        density,
        ball_model=ball_model,
        wall_model=wall_model,
        gravity=(0.0, 0.0, 0.0),
    )
    simulation_options.setdefault("dt", probe.critical_time_step() * 0.1)
    planes: list[Plane] = box_walls(lo, hi, model=wall_model, top=True)
    sim = Simulation(
        position,
        radii * start_scale,
        density,
        ball_model=ball_model,
        wall_model=wall_model,
        planes=planes,
        **simulation_options,
    )
    factor = (final_scale / start_scale) ** (1.0 / growth_steps)
    for _ in range(growth_steps):
        sim.scale_radii(factor)
        sim.step(steps_per_growth)
    settle(sim, criteria, progress)
    return sim


def porosity_in_box(sim: Simulation, box_lo, box_hi) -> float:
    """Void fraction of a closed box filled by the simulation's spheres (all inside it)."""
    volume = float(np.prod(np.asarray(box_hi, dtype=float) - np.asarray(box_lo, dtype=float)))
    return 1.0 - float(np.sum(4.0 / 3.0 * math.pi * sim.radius**3)) / volume
