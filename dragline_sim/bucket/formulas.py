"""The thesis's bucket-force and energy formulas, eq. 3.32-3.37 (section 3.3.1), as pure functions.

Symbols (SI): rho_f formation particle density (kg/m^3), sum V_i the volume of the particles in
the bucket (m^3), rho_b V_b the bucket's mass (kg), mu_sm soil-metal friction, theta the
bucket's inclination (rad), alpha_f the limiting factor of f3 (0 < alpha_f < 1), g = 9.81 m/s^2.

Two corrections to the printed equations, both stated where they apply:

- eq. 3.36 prints its inertia term as ``rho_f x_b' (sum V_i + rho_b V_b)``, a velocity times a
  mixed sum; the text names it the inertia force of the payload and bucket, f5 = M_SL x_b''. It
  is computed here as f5 = (rho_f sum V_i + rho_b V_b) * acceleration.
- eq. 3.36 puts the cutting force f4 inside the friction bracket (``mu_sm (... + f4) cos
  theta``); the text decomposes the drag force into the resistances f2, f3, f4 plus inertia f5
  (f7 neglected), so F_D = f2 + f3 + f4 + f5 here; the printed form is
  :func:`drag_force_as_printed`, kept for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

G = 9.81


def payload_weight(particle_density: float, particle_volume_m3: float) -> float:
    """f1 (N), eq. 3.32: gamma_f sum V_i."""
    return particle_density * G * particle_volume_m3


def suspended_mass(particle_density: float, particle_volume_m3: float, bucket_mass_kg: float):
    """M_SL (kg), eq. 3.33: rho_f sum V_i + rho_b V_b."""
    return particle_density * particle_volume_m3 + bucket_mass_kg


def floor_friction(f1: float, bucket_mass_kg: float, friction_sm: float, theta: float) -> float:
    """f2 (N), eq. 3.34: mu_sm (gamma_f sum V_i + gamma_b V_b) cos theta."""
    return friction_sm * (f1 + bucket_mass_kg * G) * math.cos(theta)


def payload_floor_friction(f1: float, friction_sm: float, alpha_f: float) -> float:
    """f3 (N), eq. 3.35: mu_sm alpha_f gamma_f sum V_i."""
    return friction_sm * alpha_f * f1


@dataclass(frozen=True)
class DragForceTerms:
    """The terms of eq. 3.36 (N) and the drag force they add up to."""

    f1_payload: float
    f2_floor_friction: float
    f3_payload_friction: float
    f4_cutting: float
    f5_inertia: float
    f6_bucket_weight: float
    f7_side_friction: float  # neglected in the thesis (f7 << f2, f3, f4): reported as 0
    drag_force: float


def drag_force_terms(
    particle_density: float,
    particle_volume_m3: float,
    bucket_mass_kg: float,
    friction_sm: float,
    theta: float,
    alpha_f: float,
    cutting_force_n: float,
    acceleration_m_per_s2: float,
) -> DragForceTerms:
    """F_D (N) = f2 + f3 + f4 + f5 (eq. 3.36, with the corrections in the module docstring).

    cutting_force_n: f4, the contact force on the lip and teeth along the drag (N).
    """
    if not 0.0 <= alpha_f <= 1.0:
        raise ValueError(f"alpha_f must lie in [0, 1], got {alpha_f}")
    f1 = payload_weight(particle_density, particle_volume_m3)
    f2 = floor_friction(f1, bucket_mass_kg, friction_sm, theta)
    f3 = payload_floor_friction(f1, friction_sm, alpha_f)
    f5 = suspended_mass(particle_density, particle_volume_m3, bucket_mass_kg) * (
        acceleration_m_per_s2
    )
    return DragForceTerms(
        f1_payload=f1,
        f2_floor_friction=f2,
        f3_payload_friction=f3,
        f4_cutting=cutting_force_n,
        f5_inertia=f5,
        f6_bucket_weight=bucket_mass_kg * G,
        f7_side_friction=0.0,
        drag_force=f2 + f3 + cutting_force_n + f5,
    )


def drag_force_as_printed(
    particle_density: float,
    particle_volume_m3: float,
    bucket_mass_kg: float,
    friction_sm: float,
    theta: float,
    alpha_f: float,
    cutting_force_n: float,
    acceleration_m_per_s2: float,
) -> float:
    """Eq. 3.36 as printed, with its velocity read as the acceleration the text names:
    M_SL x_b'' + mu_sm (gamma_f sum V_i + gamma_b V_b + alpha_f f1 + f4) cos theta (N)."""
    f1 = payload_weight(particle_density, particle_volume_m3)
    inertia = suspended_mass(particle_density, particle_volume_m3, bucket_mass_kg)
    bracket = f1 + bucket_mass_kg * G + alpha_f * f1 + cutting_force_n
    return inertia * acceleration_m_per_s2 + friction_sm * bracket * math.cos(theta)


def drag_energy(
    particle_density: float,
    particle_volume_m3: float,
    bucket_mass_kg: float,
    speed_m_per_s: float,
    distance_m: float,
) -> float:
    """E_D (J), eq. 3.37: (rho_f sum V_i + rho_b V_b) (v^2 / 2 + g x_b)."""
    mass = suspended_mass(particle_density, particle_volume_m3, bucket_mass_kg)
    return mass * (0.5 * speed_m_per_s**2 + G * distance_m)
