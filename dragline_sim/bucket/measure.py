"""What a bucket-fill run measures at each interval (thesis 3.3.1, 3.3.6, 5.4): payload in the
measuring region, fill factor, drag force from the contact forces and from eq. 3.36, drag energy
from the boundary work and from eq. 3.37, the density of the nine zones of Figure 5.17.

:func:`measure` is a pure function of the particle state, the bucket pose and the contact forces;
the run loop calls it and writes one CSV row per call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dragline_sim.bucket import formulas
from dragline_sim.bucket.geometry import to_bucket_frame, zone_densities
from dragline_sim.bucket.shapes import BucketShape

ZONE_NAMES = ("I", "II", "III", "IV", "V", "VI", "VII", "VIII", "IX")


@dataclass(frozen=True)
class BucketState:
    """The bucket at one instant: pose, velocity, and the contact forces on it (world, SI)."""

    time_s: float
    drag_distance_m: float
    rotation: np.ndarray  # (3, 3) bucket frame -> world
    lip_position_m: np.ndarray  # (3,) world position of the lip's cutting edge
    velocity_m_per_s: np.ndarray  # (3,)
    acceleration_m_per_s2: float  # along the drag
    body_force_n: np.ndarray  # (3,) force of the particles on the bucket minus the lip
    lip_force_n: np.ndarray  # (3,) ... on the lip and teeth
    boundary_work_j: float  # work done by the bucket on the particles so far


def measure(
    state: BucketState,
    shape: BucketShape,
    position: np.ndarray,
    radius: np.ndarray,
    mass: np.ndarray,
    particle_density: float,
    bulk_density: float,
    bucket_mass_kg: float,
    friction_sm: float,
    alpha_of_fill,
) -> dict[str, float]:
    """One row of measurements (SI; payload also in tonnes)."""
    local = to_bucket_frame(position, state.rotation, state.lip_position_m)
    inside = shape.region.contains(local)
    payload = float(mass[inside].sum())
    solid_volume = float((4.0 / 3.0 * math.pi * radius[inside] ** 3).sum())
    fill = payload / (bulk_density * shape.rated_capacity_m3)
    alpha = alpha_of_fill(fill)
    total = state.body_force_n + state.lip_force_n
    drag_direction = np.array([1.0, 0.0, 0.0])
    contact_drag = -float(total @ drag_direction)  # resistance against the drag, N
    cutting = -float(state.lip_force_n @ drag_direction)
    theta = math.atan2(-state.rotation[2, 0], state.rotation[0, 0])  # nose-down pitch, rad
    args = (
        particle_density,
        solid_volume,
        bucket_mass_kg,
        friction_sm,
        theta,
        alpha,
        cutting,
        state.acceleration_m_per_s2,
    )
    terms = formulas.drag_force_terms(*args)
    speed = float(np.linalg.norm(state.velocity_m_per_s))
    row = {
        "time_s": state.time_s,
        "drag_distance_m": state.drag_distance_m,
        "lip_x_m": float(state.lip_position_m[0]),
        "lip_z_m": float(state.lip_position_m[2]),
        "payload_kg": payload,
        "payload_t": payload / 1000.0,
        "particles_in_bucket": int(inside.sum()),
        "fill_factor": fill,
        "alpha_f": alpha,
        "contact_fx_n": float(total[0]),
        "contact_fy_n": float(total[1]),
        "contact_fz_n": float(total[2]),
        "drag_force_contact_n": contact_drag,
        "f1_payload_n": terms.f1_payload,
        "f2_floor_friction_n": terms.f2_floor_friction,
        "f3_payload_friction_n": terms.f3_payload_friction,
        "f4_cutting_n": terms.f4_cutting,
        "f5_inertia_n": terms.f5_inertia,
        "f6_bucket_weight_n": terms.f6_bucket_weight,
        "f7_side_friction_n": terms.f7_side_friction,
        "drag_force_formula_n": terms.drag_force,
        "drag_force_as_printed_n": formulas.drag_force_as_printed(*args),
        "drag_energy_contact_j": state.boundary_work_j,
        "drag_energy_formula_j": formulas.drag_energy(
            particle_density, solid_volume, bucket_mass_kg, speed, state.drag_distance_m
        ),
    }
    densities = zone_densities(shape.zones, local, radius, mass)
    for name, value in zip(ZONE_NAMES, densities, strict=True):
        row[f"zone_{name}_kg_per_m3"] = float(value)
    return row


COLUMNS = (
    "step",
    "time_s",
    "drag_distance_m",
    "lip_x_m",
    "lip_z_m",
    "payload_kg",
    "payload_t",
    "particles_in_bucket",
    "fill_factor",
    "alpha_f",
    "contact_fx_n",
    "contact_fy_n",
    "contact_fz_n",
    "drag_force_contact_n",
    "f1_payload_n",
    "f2_floor_friction_n",
    "f3_payload_friction_n",
    "f4_cutting_n",
    "f5_inertia_n",
    "f6_bucket_weight_n",
    "f7_side_friction_n",
    "drag_force_formula_n",
    "drag_force_as_printed_n",
    "drag_energy_contact_j",
    "drag_energy_formula_j",
    *(f"zone_{name}_kg_per_m3" for name in ZONE_NAMES),
    "particles",
    "escaped",
    "max_speed_m_per_s",
)
