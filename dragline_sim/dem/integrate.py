"""Velocity-Verlet (leapfrog) integration of translation and rotation (thesis 3.3-3.6).

A step is: half kick with the forces at t, drift to t + dt (3.5), forces at t + dt, half kick.
The two half kicks together equal the leapfrog update (3.3-3.4) with velocities at half steps;
keeping them apart gives velocities at whole steps, which energy bookkeeping needs.
Optional local (non-viscous) damping as PFC uses for quasi-static work: each component of the
unbalanced force is reduced by ``local_damping * |F| * sign(v)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange


@njit(cache=True, inline="always", error_model="numpy")
def _damped(f: float, v: float, local_damping: float) -> float:
    if local_damping == 0.0 or v == 0.0:
        return f
    return f - local_damping * abs(f) * (1.0 if v > 0.0 else -1.0)


@njit(cache=True, inline="always", error_model="numpy")
def _half_kick(i, velocity, spin, force, torque, mass, inertia, gravity, half, local_damping):
    """v += (F/m + g) dt/2 and w += T/I dt/2 for particle i; returns its new speed squared."""
    m = mass[i]
    speed2 = 0.0
    for d in range(3):
        f = _damped(force[i, d] + m * gravity[d], velocity[i, d], local_damping)
        velocity[i, d] += f / m * half
        spin[i, d] += _damped(torque[i, d], spin[i, d], local_damping) / inertia[i] * half
        speed2 += velocity[i, d] * velocity[i, d]
    return speed2


@njit(cache=True, inline="always", error_model="numpy")
def _drift(i, position, velocity, dt, position_at_build):
    """x += v dt (eq. 3.5) for particle i; returns its squared displacement since the rebuild."""
    moved = 0.0
    for d in range(3):
        position[i, d] += velocity[i, d] * dt
        delta = position[i, d] - position_at_build[i, d]
        moved += delta * delta
    return moved


@njit(cache=True, parallel=True, error_model="numpy")
def kick_drift(position, velocity, spin, force, torque, mass, inertia, gravity, dt,
               local_damping, position_at_build):  # fmt: skip
    """Half kick then drift; returns the largest squared displacement since the last rebuild.

    position, velocity, spin, force, torque: (N, 3) SI; mass, inertia (N,) kg, kg m^2;
    gravity (3,) m/s^2; position_at_build (N, 3) m.
    """
    half = 0.5 * dt
    largest = 0.0
    for i in prange(position.shape[0]):
        _half_kick(i, velocity, spin, force, torque, mass, inertia, gravity, half, local_damping)
        largest = max(largest, _drift(i, position, velocity, dt, position_at_build))
    return largest


@njit(cache=True, parallel=True, error_model="numpy")
def kick_kick_drift(position, velocity, spin, force, torque, mass, inertia, gravity, dt,
                    local_damping, position_at_build, speed_limit):  # fmt: skip
    """:func:`kick` of one step and :func:`kick_drift` of the next in one sweep (the same
    arithmetic, in the same order, per particle: results are identical to the two calls).

    Returns (number of particles over the speed limit after the kick, largest squared
    displacement since the last rebuild).
    """
    half = 0.5 * dt
    largest = 0.0
    bad = 0
    for i in prange(position.shape[0]):
        speed2 = _half_kick(
            i, velocity, spin, force, torque, mass, inertia, gravity, half, local_damping
        )
        if not (speed2 <= speed_limit * speed_limit):  # also true for NaN
            bad += 1
        _half_kick(i, velocity, spin, force, torque, mass, inertia, gravity, half, local_damping)
        largest = max(largest, _drift(i, position, velocity, dt, position_at_build))
    return bad, largest


@njit(cache=True, parallel=True, error_model="numpy")
def kick(velocity, spin, force, torque, mass, inertia, gravity, dt, local_damping, speed_limit):
    """Second half kick; returns the number of particles whose speed is NaN or over the limit."""
    half = 0.5 * dt
    bad = 0
    for i in prange(velocity.shape[0]):
        speed2 = _half_kick(
            i, velocity, spin, force, torque, mass, inertia, gravity, half, local_damping
        )
        if not (speed2 <= speed_limit * speed_limit):  # also true for NaN
            bad += 1
    return bad


@njit(cache=True, parallel=True)
def mechanical_energy(position, velocity, spin, mass, inertia, gravity):
    """(translational kinetic, rotational kinetic, gravitational potential) energy (J).

    Potential is -sum m g.x, zero at the origin.
    """
    n = position.shape[0]
    kinetic = 0.0
    rotational = 0.0
    potential = 0.0
    for i in prange(n):
        v2 = velocity[i, 0] ** 2 + velocity[i, 1] ** 2 + velocity[i, 2] ** 2
        w2 = spin[i, 0] ** 2 + spin[i, 1] ** 2 + spin[i, 2] ** 2
        kinetic += 0.5 * mass[i] * v2
        rotational += 0.5 * inertia[i] * w2
        potential -= mass[i] * (
            gravity[0] * position[i, 0] + gravity[1] * position[i, 1] + gravity[2] * position[i, 2]
        )
    return kinetic, rotational, potential


def critical_time_step(mass, radius, ball_stiffness, wall_stiffness) -> float:
    """min over particles of sqrt(m / k) (s), k the larger of its ball and wall normal stiffness.

    ball_stiffness, wall_stiffness: (N,) per-particle normal/shear stiffness maxima (N/m). The
    engine multiplies this by a safety factor (default 0.1: about 20 steps per ball-ball contact).
    """
    k = np.maximum(ball_stiffness, wall_stiffness)
    return float(np.min(np.sqrt(mass / k))) if len(mass) else math.inf


@njit(cache=True, error_model="numpy")
def drift_planes(plane_point, plane_velocity, plane_normal, plane_point_at_build, dt):
    """Move each plane's point by its velocity times dt (plane_point (W, 3) m, in place);
    returns the largest distance (m) a plane has moved along its normal since the rebuild.
    One compiled call in place of the few numpy operations of each step it replaces."""
    largest = 0.0
    for w in range(plane_point.shape[0]):
        along = 0.0
        for d in range(3):
            plane_point[w, d] += plane_velocity[w, d] * dt
            along += (plane_point[w, d] - plane_point_at_build[w, d]) * plane_normal[w, d]
        largest = max(largest, abs(along))
    return largest
