"""The triaxial cell: six walls (frictionless by default) around the specimen, servos, readings.

The walls are the engine's planes in :func:`dragline_sim.dem.boundaries.box_walls` order,
``min_x, max_x, min_y, max_y, min_z, max_z``; z is the axial direction. A wall's stress is the
compressive force the particles exert on it over its current face area (the box's other two
extents, read from the wall positions), so it is a principal stress when the walls are
frictionless.

Servo (as in PFC's triaxial example): a servo wall moves along its normal at
G (F_target - F), capped, with G = factor / (k_wall dt), k_wall the summed normal stiffness of
the wall's contacts (eq. 3.19-3.22: k = pi r E* for a ball-facet contact). Per step the force
then moves ``factor`` of the way to its target as far as the wall's own springs go.
"""

from __future__ import annotations

import math

import numpy as np

from dragline_sim.dem.boundaries import Plane, box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation

__all__ = [
    "AXIAL",
    "LATERAL",
    "WALL_NAMES",
    "box_of",
    "build_cell",
    "critical_step",
    "face_areas",
    "wall_forces",
    "wall_stiffness",
]

WALL_NAMES = ("min_x", "max_x", "min_y", "max_y", "min_z", "max_z")
LATERAL = (0, 1, 2, 3)
AXIAL = (4, 5)
_AXIS = (0, 0, 1, 1, 2, 2)

# a wall touched by few balls (a loose start) gets at least this fraction of a close-packed
# monolayer's contacts in its stiffness estimate, so that its servo is not too fast at first touch
_MIN_CONTACT_FRACTION = 0.3
_MONOLAYER_DENSITY = math.pi / (2.0 * math.sqrt(3.0))  # area fraction of hexagonal disks


def box_of(sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
    """(lo (3,), hi (3,)) m: the current box spanned by the six walls of a cell simulation."""
    point = sim.plane_point
    lo = np.array([point[0, 0], point[2, 1], point[4, 2]])
    hi = np.array([point[1, 0], point[3, 1], point[5, 2]])
    return lo, hi


def face_areas(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Areas (6,) m^2 of the six faces of the box [lo, hi], in wall order."""
    extent = np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)
    yz, xz, xy = extent[1] * extent[2], extent[0] * extent[2], extent[0] * extent[1]
    return np.array([yz, yz, xz, xz, xy, xy])


def wall_forces(sim: Simulation) -> np.ndarray:
    """Compressive normal force (6,) N the particles exert on each wall (>= 0 when pushed)."""
    resultants = sim.boundary_forces()
    return np.array(
        [
            -float(np.dot(resultants[name][0], sim.plane_normal[k]))
            for k, name in enumerate(WALL_NAMES)
        ]
    )


def wall_stiffness(
    position: np.ndarray,
    radius: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    model: LinearContactModel,
) -> np.ndarray:
    """Summed normal stiffness (6,) N/m of the balls touching each wall of the box [lo, hi].

    position (N, 3) m, radius (N,) m. A wall with fewer contacts than ``_MIN_CONTACT_FRACTION``
    of a close-packed monolayer of mean-size balls is given that many (a loose start).
    """
    r_mean = float(np.mean(radius))
    k_ball = _facet_normal_stiffness(model, np.asarray(radius, dtype=float))
    k_mean = float(_facet_normal_stiffness(model, np.array([r_mean]))[0])
    areas = face_areas(lo, hi)
    out = np.zeros(6)
    for k in range(6):
        axis = _AXIS[k]
        gap = position[:, axis] - lo[axis] if k % 2 == 0 else hi[axis] - position[:, axis]
        stiffness = float(np.sum(k_ball[gap < radius]))
        floor = _MIN_CONTACT_FRACTION * _MONOLAYER_DENSITY * areas[k] / (math.pi * r_mean**2)
        out[k] = max(stiffness, floor * k_mean)
    return out


def _facet_normal_stiffness(model: LinearContactModel, radius: np.ndarray) -> np.ndarray:
    """k_n (N,) N/m of ball-facet contacts, eq. 3.19-3.22: pi r^2 E* / r, or the given k_n."""
    if model.effective_modulus is None:
        return np.full(radius.shape, float(model.normal_stiffness))
    return math.pi * radius * model.effective_modulus


def build_cell(
    position: np.ndarray,
    radius: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    density: float,
    *,
    ball_model: LinearContactModel,
    wall_model: LinearContactModel,
    servo_targets_n: np.ndarray,
    wall_velocity: np.ndarray,
    servo_gain_factor: float,
    servo_max_speed: np.ndarray,
    time_step_safety: float,
    local_damping: float,
    velocity: np.ndarray | None = None,
    spin: np.ndarray | None = None,
    dt: float | None = None,
) -> Simulation:
    """A cell simulation: six walls on the box [lo, hi], without gravity.

    servo_targets_n (6,) N: a wall's servo force target, NaN for a wall without servo, which
    moves at its ``wall_velocity`` (6,) m/s along its normal (positive: into the specimen).
    servo_max_speed (6,) m/s caps the servos. ``dt`` defaults to ``time_step_safety`` sqrt(m/k).
    """
    walls = box_walls(lo, hi, model=wall_model, top=True)
    if dt is None:
        dt = time_step_safety * critical_step(radius, density, ball_model, wall_model)
    stiffness = wall_stiffness(position, radius, lo, hi, wall_model)
    planes: list[Plane] = []
    for k, wall in enumerate(walls):
        target = float(servo_targets_n[k])
        servo = not math.isnan(target)
        planes.append(
            Plane(
                point=wall.point,
                normal=wall.normal,
                velocity=wall.normal * (0.0 if servo else float(wall_velocity[k])),
                model=wall_model,
                name=WALL_NAMES[k],
                servo_force_n=target if servo else None,
                servo_gain_m_per_s_per_n=servo_gain_factor / (stiffness[k] * dt),
                servo_max_speed_m_per_s=float(servo_max_speed[k]),
            )
        )
    return Simulation(
        position,
        radius,
        density,
        ball_model=ball_model,
        wall_model=wall_model,
        velocity=velocity,
        spin=spin,
        planes=planes,
        gravity=(0.0, 0.0, 0.0),
        dt=dt,
        local_damping=local_damping,
    )


def critical_step(
    radius: np.ndarray, density: float, ball: LinearContactModel, wall: LinearContactModel
) -> float:
    """min over balls of sqrt(m/k) (s), k the stiffest of its ball-ball and ball-wall springs
    (as the engine's ``critical_time_step``); radius (N,) m, density kg/m^3."""
    mass = 4.0 / 3.0 * math.pi * np.asarray(radius) ** 3 * density
    k = np.maximum(ball.self_stiffness(radius), wall.self_stiffness(radius, facet=True))
    return float(np.min(np.sqrt(mass / k)))
