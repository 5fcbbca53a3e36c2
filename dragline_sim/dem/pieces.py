"""The pieces of the linear contact law (thesis 3.7-3.22), each a small compiled function.

Families, in the order a contact evaluates them: stiffness (eq. 3.19-3.22), contact kinematics
(overlap crossing 3.11, relative velocity, contact mass 3.14), the normal spring (absolute or
incremental, 3.12) and normal dashpot (full or no-tension, 3.13), the tangential spring with its
Coulomb limit on F_n^l or on the total normal force (3.12, 3.16-3.17) and the shear dashpot
(full or slip-cut, 3.13), with the dashpot force and work they share (3.13, 3.18). Effects
beyond the linear model (rolling resistance, cohesion) are in :mod:`dragline_sim.dem.effects`;
:mod:`dragline_sim.dem.law` composes a law from the pieces a model names, through the tables at
the end of each family (``STIFFNESSES``, ``NORMAL_SPRINGS``, ...); the history slots the pieces
keep are named in :mod:`dragline_sim.dem.history`.

Every piece is ``@piece``: compiled by Numba and inlined (``inline="always"``, at Numba's IR
level) into whatever calls it, so that a composed law and the loop that applies it compile to
one function, with the loop's floating-point options (the pair loop's ``fastmath`` flags apply
to the pieces inside it; the facet loop has none). Numba keys the on-disk cache of a closure by
a pickle of what the closure holds, and a compiled function pickles with an id drawn at random
in each process: a loop closing over a composed law would never find its cached machine code
again. :func:`stable_name` fixes that id (a piece's module and name, a law's configuration), so
the key is the same in every process; the pickle still holds each function's code, so editing a
piece recompiles exactly the laws that use it.

Conventions (differ in sign from the thesis, see :mod:`dragline_sim.symbols`): ``overlap > 0``
in contact; the normal points from body 1 towards body 2; forces returned act on body 1; body 2
is a facet when its radius, mass and inertia are inf.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

from numba import njit

from dragline_sim.dem.history import H_DASHPOT, H_NORMAL_FORCE, H_SHEAR


def stable_name(dispatcher, name: str):
    """Give a compiled function the same identity ``name`` in every process; returns it.

    Uses ``Dispatcher._set_uuid`` (numba/core/dispatcher.py), which exists for this purpose
    in deserialisation; if a Numba version lacks it, laws still compile, only not from cache.
    """
    set_uuid = getattr(dispatcher, "_set_uuid", None)
    if set_uuid is not None:
        try:
            set_uuid(f"dragline_sim.dem.law:{name}")
        except AssertionError:  # an id was drawn already: keep it (no cache hits, still right)
            pass
    return dispatcher


def piece(fn: Callable) -> Callable:
    """Compile ``fn`` as a law piece: inlined where called, with a stable identity."""
    compiled = njit(cache=True, inline="always", error_model="numpy")(fn)
    return stable_name(compiled, f"{fn.__module__}.{fn.__qualname__}")


# --- parameters -----------------------------------------------------------------------------------


class ContactParameters(NamedTuple):
    """The numbers a compiled law reads, by name (SI units): run-time values, so a calibration
    sweep changes them without recompiling. They travel to the loops as float64 rows in this
    field order (``np.array(parameters)``; one row per boundary body for the facet loop), and
    :func:`read_parameters` turns a row back into this named tuple, which the loop keeps in
    registers; pieces read ``p.friction``."""

    effective_modulus: float  # E* (Pa); read by stiffness_from_modulus
    stiffness_ratio: float  # k* = k_n / k_s (-)
    normal_stiffness: float  # k_n (N/m); read by constant_stiffness
    shear_stiffness: float  # k_s (N/m); read by constant_stiffness
    friction: float  # mu (-); inf: no Coulomb limit
    normal_damping_ratio: float  # beta_n (-), fraction of critical
    shear_damping_ratio: float  # beta_s (-)
    normal_damping_rate: float  # gamma_n (1/s): adds gamma_n m_c to the normal dashpot
    shear_damping_rate: float  # gamma_s (1/s)
    rolling_friction: float  # mu_r (-)
    rolling_damping_ratio: float  # eta_r (-)
    rolling_stiffness_factor: float  # k_r = factor k_n mu_r^2 R_r^2
    surface_energy: float  # Gamma (J/m^2), JKR cohesion
    cohesion_energy_density: float  # k_c (J/m^3), contact-area (SJKR) cohesion


N_PARAMETERS = len(ContactParameters._fields)


@piece
def read_parameters(row):
    """The named parameters of a float64 row (N_PARAMETERS,) in ContactParameters's order.
    (A named tuple passed from Python costs the dispatcher 4 us a call to type; a row 0.6.)"""
    return ContactParameters(
        row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7], row[8], row[9],
        row[10], row[11], row[12], row[13],
    )  # fmt: skip


# --- stiffness (eq. 3.19-3.22): (p, radius_1, radius_2) -> (k_n, k_s) -----------------------------


@piece
def stiffness_from_modulus(p, radius_1, radius_2):
    """Eq. 3.19-3.22: k_n = A E*/L, k_s = k_n/k*, with A = pi r^2, r = min(R1, R2) and
    L = R1 + R2 for two balls; r = L = R1 against a facet. Reads p.effective_modulus and
    p.stiffness_ratio."""
    if math.isinf(radius_2):
        r = radius_1
        length = radius_1
    else:
        r = min(radius_1, radius_2)
        length = radius_1 + radius_2
    kn = math.pi * r * r * p.effective_modulus / length
    return kn, kn / p.stiffness_ratio


@piece
def constant_stiffness(p, radius_1, radius_2):
    """k_n and k_s given directly (LIGGGHTS's ``hooke/stiffness``): p.normal_stiffness and
    p.shear_stiffness, whatever the radii."""
    return p.normal_stiffness, p.shear_stiffness


STIFFNESSES = {"modulus": stiffness_from_modulus, "constant": constant_stiffness}


# --- contact kinematics ---------------------------------------------------------------------------
# Quantities several pieces share: the overlap-crossing fraction (eq. 3.11), the parts of the
# relative velocity, the contact mass (eq. 3.14), the pair's effective radius and rolling inertia.


@piece
def overlap_crossing(overlap, previous_overlap):
    """Eq. 3.11: (alpha, previous overlap). When the contact formed during this step (a gap
    at the last one), only the part alpha = overlap / (overlap - previous) of the step's
    relative motion happened in contact; a contact with no last step (NaN) starts from 0."""
    alpha = 1.0
    if previous_overlap < 0.0:
        alpha = overlap / (overlap - previous_overlap)
    elif math.isnan(previous_overlap):
        previous_overlap = 0.0
    return alpha, previous_overlap


@piece
def split_velocity(nx, ny, nz, vx, vy, vz):
    """(approach speed, tangential velocity (3)) of the relative velocity v of body 2 with
    respect to body 1 at the contact, n the unit normal from body 1 to body 2; the approach
    speed -v.n is positive while the bodies close."""
    vn_rel = vx * nx + vy * ny + vz * nz
    return -vn_rel, vx - vn_rel * nx, vy - vn_rel * ny, vz - vn_rel * nz


@piece
def contact_mass(mass_1, mass_2):
    """m_c of eq. 3.14: m1 against a facet (m2 = inf), else the reduced mass m1 m2/(m1 + m2).

    The thesis prints m1/(m1+m2) for ball-ball, which is dimensionless; the reduced mass gives
    the analytic restitution of a pair.
    """
    if math.isinf(mass_2):
        return mass_1
    return mass_1 * mass_2 / (mass_1 + mass_2)


@piece
def effective_radius(radius_1, radius_2):
    """R* = R1 R2/(R1 + R2), or R1 against a facet (R2 = inf)."""
    if math.isinf(radius_2):
        return radius_1
    return radius_1 * radius_2 / (radius_1 + radius_2)


@piece
def rolling_inertia(inertia_1, inertia_2, mass_1, mass_2, radius_1, radius_2):
    """I_r (kg m^2): each body's moment of inertia about the contact point, I + m R^2, reduced
    over the pair like a mass (body 1's alone against a facet, I2 = inf)."""
    about_contact_1 = inertia_1 + mass_1 * radius_1 * radius_1
    if math.isinf(inertia_2):
        return about_contact_1
    about_contact_2 = inertia_2 + mass_2 * radius_2 * radius_2
    return about_contact_1 * about_contact_2 / (about_contact_1 + about_contact_2)


# --- dashpots: coefficient, force and work (eq. 3.13, 3.18) ---------------------------------------


@piece
def dashpot_coefficient(ratio, rate, mc, k):
    """c = 2 beta sqrt(m_c k) + gamma m_c (N s/m): beta a fraction of critical damping (eq.
    3.13), gamma a damping rate (1/s), for codes that scale damping by mass."""
    c = rate * mc
    if ratio != 0.0:
        c += 2.0 * ratio * math.sqrt(mc * k)
    return c


@piece
def dashpot_force(fn_dashpot, cs, nx, ny, nz, tx, ty, tz, vx, vy, vz, history, row, dt):
    """(d (3), work): the dashpot force on body 1, -F_n^d n + c_s t (N), and its work over the
    step (J, >= 0) by the trapezoidal rule, the mean of last step's and this step's force
    times the relative displacement v dt, as velocity Verlet applies forces. Keeps the force
    in the history's dashpot slot for the next step."""
    # written c_s t - F_n^d n (not -F_n^d n + c_s t): under the pair loop's "contract" flag the
    # compiler fuses the first product into a multiply-add, and this order fuses c_s t, as the
    # engine always did (trajectories stay equal to the bit across the refactor of issue 22)
    dx = cs * tx - fn_dashpot * nx
    dy = cs * ty - fn_dashpot * ny
    dz = cs * tz - fn_dashpot * nz
    work = (
        0.5
        * dt
        * (
            (dx + history[row, H_DASHPOT]) * vx
            + (dy + history[row, H_DASHPOT + 1]) * vy
            + (dz + history[row, H_DASHPOT + 2]) * vz
        )
    )
    history[row, H_DASHPOT] = dx
    history[row, H_DASHPOT + 1] = dy
    history[row, H_DASHPOT + 2] = dz
    return dx, dy, dz, work


@piece
def release_dashpot(history, row):
    """A contact that opened keeps no dashpot force."""
    history[row, H_DASHPOT] = 0.0
    history[row, H_DASHPOT + 1] = 0.0
    history[row, H_DASHPOT + 2] = 0.0


# --- normal spring (eq. 3.12) and normal dashpot (eq. 3.13) ---------------------------------------
# Normal springs: (kn, overlap, previous_overlap, alpha, history, row) -> F_n^l (N, compressive
# >= 0); normal dashpots: (p, mc, kn, approach_speed, fn_linear) -> F_n^d (N, along -n on body 1
# like F_n^l). NORMAL_SPRINGS and NORMAL_DASHPOTS map a model's choice to its pieces.


@piece
def absolute_normal_spring(kn, overlap, previous_overlap, alpha, history, row):
    """Eq. 3.12, absolute: F_n^l = k_n overlap."""
    return kn * overlap


@piece
def incremental_normal_spring(kn, overlap, previous_overlap, alpha, history, row):
    """Eq. 3.12, incremental: F_n^l += k_n alpha (overlap - previous overlap), floored at 0;
    kept in the history's normal_force slot."""
    fn_linear = history[row, H_NORMAL_FORCE] + kn * alpha * (overlap - previous_overlap)
    fn_linear = max(fn_linear, 0.0)
    history[row, H_NORMAL_FORCE] = fn_linear
    return fn_linear


@piece
def absolute_last_force(kn, overlap, history, row):
    """F_n^l at the contact's last evaluation, from its overlap."""
    return kn * overlap


@piece
def incremental_last_force(kn, overlap, history, row):
    """F_n^l at the contact's last evaluation, from the history."""
    return history[row, H_NORMAL_FORCE]


@piece
def keep_no_normal_force(history, row):
    """The absolute spring keeps nothing to clear when a contact opens."""


@piece
def release_normal_force(history, row):
    """An opened contact's incremental spring starts again from zero."""
    history[row, H_NORMAL_FORCE] = 0.0


@piece
def full_normal_dashpot(p, mc, kn, approach_speed, fn_linear):
    """Eq. 3.13, "full normal": F_n^d = c_n v_approach, c_n from p.normal_damping_ratio and
    p.normal_damping_rate (:func:`dashpot_coefficient`)."""
    cn = dashpot_coefficient(p.normal_damping_ratio, p.normal_damping_rate, mc, kn)
    return cn * approach_speed


@piece
def no_tension_normal_dashpot(p, mc, kn, approach_speed, fn_linear):
    """Eq. 3.13, "no-tension normal": the full dashpot, but never pulling harder than the
    spring pushes (F_n^l + F_n^d >= 0)."""
    return max(full_normal_dashpot(p, mc, kn, approach_speed, fn_linear), -fn_linear)


class NormalSpring(NamedTuple):
    """The pieces of one normal spring: its force, its last force (for energies and rolling
    resistance), and what it clears when the contact opens."""

    force: object  # (kn, overlap, previous_overlap, alpha, history, row) -> F_n^l
    last_force: object  # (kn, overlap, history, row) -> F_n^l
    release: object  # (history, row) -> None


NORMAL_SPRINGS = {
    "absolute": NormalSpring(absolute_normal_spring, absolute_last_force, keep_no_normal_force),
    "incremental": NormalSpring(
        incremental_normal_spring, incremental_last_force, release_normal_force
    ),
}
NORMAL_DASHPOTS = {"full": full_normal_dashpot, "no_tension": no_tension_normal_dashpot}


# --- tangential spring, Coulomb limit (eq. 3.12, 3.16-3.17), shear dashpot ------------------------
# The shear spring is incremental: last step's force turned into the current tangent plane keeping
# its magnitude, plus k_s times this step's tangential displacement in contact; above the Coulomb
# limit it is scaled back onto it, and the part of the displacement it did not take up slipped.
# Friction limits: (p, fn_linear, fn_dashpot) -> F_s^mu (N); shear dashpots: (p, mc, ks, sliding)
# -> c_s (N s/m). FRICTION_LIMITS and SHEAR_DASHPOTS map a model's choice to its pieces.


@piece
def shear_spring_trial(history, row, nx, ny, nz, tx, ty, tz, alpha, ks, dt):
    """(trial force (3), turned old force (3), displacement (3)), flat: last step's shear force
    from the history turned into the plane normal to n keeping its magnitude, plus k_s alpha t
    dt, t the tangential relative velocity (m/s)."""
    sx = history[row, H_SHEAR]
    sy = history[row, H_SHEAR + 1]
    sz = history[row, H_SHEAR + 2]
    old_mag2 = sx * sx + sy * sy + sz * sz
    if old_mag2 > 0.0:
        s_dot_n = sx * nx + sy * ny + sz * nz
        sx -= s_dot_n * nx
        sy -= s_dot_n * ny
        sz -= s_dot_n * nz
        new_mag2 = sx * sx + sy * sy + sz * sz
        if new_mag2 > 0.0:
            scale = math.sqrt(old_mag2 / new_mag2)
            sx *= scale
            sy *= scale
            sz *= scale
    old_sx, old_sy, old_sz = sx, sy, sz
    dsx = alpha * tx * dt
    dsy = alpha * ty * dt
    dsz = alpha * tz * dt
    sx += ks * dsx
    sy += ks * dsy
    sz += ks * dsz
    return sx, sy, sz, old_sx, old_sy, old_sz, dsx, dsy, dsz


@piece
def shear_spring(sx, sy, sz, old_sx, old_sy, old_sz, dsx, dsy, dsz, slip_limit, ks, history,
                 row):  # fmt: skip
    """(F_s (3), sliding, slip work): the trial force of :func:`shear_spring_trial` capped at
    the Coulomb limit F_s^mu (eq. 3.12), kept in the history's shear slot, and this step's
    slip work (J, >= 0, eq. 3.16-3.17): the part of the displacement the spring did not take
    up, times the mean of the old and new force."""
    trial2 = sx * sx + sy * sy + sz * sz
    sliding = trial2 > slip_limit * slip_limit
    slip_work = 0.0
    if sliding:
        scale = slip_limit / math.sqrt(trial2)
        sx *= scale
        sy *= scale
        sz *= scale
        if ks > 0.0:
            slip_x = dsx - (sx - old_sx) / ks
            slip_y = dsy - (sy - old_sy) / ks
            slip_z = dsz - (sz - old_sz) / ks
            slip_work = 0.5 * (
                (old_sx + sx) * slip_x + (old_sy + sy) * slip_y + (old_sz + sz) * slip_z
            )
    history[row, H_SHEAR] = sx
    history[row, H_SHEAR + 1] = sy
    history[row, H_SHEAR + 2] = sz
    return sx, sy, sz, sliding, slip_work


@piece
def shear_spring_energy(ks, history, row):
    """|F_s|^2 / 2 k_s (J), the energy in the shear spring (eq. 3.15); 0 when k_s = 0."""
    if not ks > 0.0:
        return 0.0
    sx, sy, sz = history[row, H_SHEAR], history[row, H_SHEAR + 1], history[row, H_SHEAR + 2]
    return 0.5 * (sx * sx + sy * sy + sz * sz) / ks


@piece
def release_shear_spring(ks, history, row):
    """Clear the shear spring of a contact that opened; returns the energy it held (J), which
    is booked as slip work (a loaded spring can open only without a friction limit)."""
    released = 0.0
    sx, sy, sz = history[row, H_SHEAR], history[row, H_SHEAR + 1], history[row, H_SHEAR + 2]
    if sx != 0.0 or sy != 0.0 or sz != 0.0:
        if ks > 0.0:
            released = 0.5 * (sx * sx + sy * sy + sz * sz) / ks
    history[row, H_SHEAR] = 0.0
    history[row, H_SHEAR + 1] = 0.0
    history[row, H_SHEAR + 2] = 0.0
    return released


@piece
def linear_friction_limit(p, fn_linear, fn_dashpot):
    """Eq. 3.12: F_s^mu = mu F_n^l (PFC), mu = p.friction (inf: no limit)."""
    return p.friction * fn_linear


@piece
def total_friction_limit(p, fn_linear, fn_dashpot):
    """F_s^mu = mu |F_n^l + F_n^d|, on the total normal force (LIGGGHTS's ``tangential
    history``). A law with ``cohesion_reduces_friction`` passes F_n^d minus the attraction, as
    LIGGGHTS does with ``tangential_reduce on`` (off by default there and here)."""
    return p.friction * abs(fn_linear + fn_dashpot)


@piece
def full_shear_dashpot(p, mc, ks, sliding):
    """Eq. 3.13, "full shear": c_s from p.shear_damping_ratio and p.shear_damping_rate."""
    return dashpot_coefficient(p.shear_damping_ratio, p.shear_damping_rate, mc, ks)


@piece
def slip_cut_shear_dashpot(p, mc, ks, sliding):
    """Eq. 3.13, "slip-cut": the full shear dashpot, off while the contact slides."""
    cs = full_shear_dashpot(p, mc, ks, sliding)
    if sliding:
        cs = 0.0
    return cs


FRICTION_LIMITS = {"linear": linear_friction_limit, "total": total_friction_limit}
SHEAR_DASHPOTS = {"full": full_shear_dashpot, "slip_cut": slip_cut_shear_dashpot}
