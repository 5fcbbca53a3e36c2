"""Contact effects beyond the linear model: rolling resistance and cohesion, two forms each.

Each effect is a few pieces (:func:`~dragline_sim.dem.pieces.piece`) that a law composes when
its model asks for the effect (:mod:`dragline_sim.dem.law`), and a stand-in that returns zeros
and compiles to nothing when it does not (:func:`no_rolling`, :func:`no_cohesion`).

Rolling resistance, an elastic-plastic rolling spring whose history lives in a table of its own
(:data:`~dragline_sim.dem.history.ROLLING_HISTORY`), which exists only beside laws that have it:

- type C (Ai et al. 2011, :func:`type_c_rolling`): k_r = 2.25 k_n mu_r^2 R*^2, capped at
  mu_r R* F_n^l, with a rolling dashpot;
- LIGGGHTS's ``rolling_friction epsd2`` (:func:`epsd2_rolling`): k_r = k_s R*^2, capped at
  mu_r R* |F_n| (the total normal force: spring and dashpot, and the cohesion with
  ``cohesion_reduces_friction``, LIGGGHTS's ``tangential_reduce``), no dashpot. The same
  mu_r gives a far stiffer spring than type C's (k_s / (2.25 k_n mu_r^2): 22 times for
  k_s = k_n / 2.5 and mu_r = 0.1), which mobilises the full moment sooner; so a coefficient
  calibrated in LIGGGHTS means the same here only in this form.

Cohesion, ``(p, overlap, radius_1, radius_2) -> F_c`` (N, >= 0), pulling body 1 towards body 2
along the normal while they overlap (the loop that applies the law directs it):

- JKR pull-off (Johnson, Kendall & Roberts 1971, :func:`jkr_attraction`): 1.5 pi Gamma R*,
  constant;
- contact-area cohesion (:func:`sjkr_attraction`, LIGGGHTS's ``cohesion sjkr``, EDEM's
  "linear cohesion"): a cohesion energy density k_c (J/m^3) times the area of the circle in
  which the two surfaces intersect, so it grows with the overlap.
"""

from __future__ import annotations

import math

from dragline_sim.dem.history import N_ROLLING, R_DASHPOT, R_SPRING
from dragline_sim.dem.pieces import effective_radius, piece, rolling_inertia

# --- rolling resistance (Ai et al. 2011, type C) --------------------------------------------------


@piece
def rolling_stiffness(p, kn, rolling_radius):
    """k_r = factor k_n mu_r^2 R_r^2 (N m/rad; factor 2.25 in 3-D, Ai et al. 2011, eq. 13)."""
    return p.rolling_stiffness_factor * kn * (p.rolling_friction * rolling_radius) ** 2


@piece
def rolling_spring_energy(p, kn, rolling_radius, rolling, row):
    """Energy (J) in the rolling spring of row ``row``: |M^k|^2 / 2 k_r."""
    kr = rolling_stiffness(p, kn, rolling_radius)
    if not kr > 0.0:
        return 0.0
    mx, my, mz = rolling[row, R_SPRING], rolling[row, R_SPRING + 1], rolling[row, R_SPRING + 2]
    return 0.5 * (mx * mx + my * my + mz * mz) / kr


@piece
def rolling_row_loaded(rolling, row):
    """Whether row ``row`` of the rolling history holds a spring or dashpot moment."""
    return (
        rolling[row, R_SPRING] != 0.0
        or rolling[row, R_SPRING + 1] != 0.0
        or rolling[row, R_SPRING + 2] != 0.0
        or rolling[row, R_DASHPOT] != 0.0
        or rolling[row, R_DASHPOT + 1] != 0.0
        or rolling[row, R_DASHPOT + 2] != 0.0
    )


@piece
def release_rolling_spring(p, kn, radius_1, radius_2, rolling, row):
    """Clear the rolling row of a contact without normal force; returns the energy the spring
    held (J), booked as plastic (slip) work."""
    if not rolling_row_loaded(rolling, row):
        return 0.0
    released = rolling_spring_energy(p, kn, effective_radius(radius_1, radius_2), rolling, row)
    for f in range(N_ROLLING):
        rolling[row, f] = 0.0
    return released


@piece
def type_c_rolling(p, fn_linear, fn_total, kn, nx, ny, nz, wx, wy, wz, radius_1, radius_2, mass_1,
                   mass_2, inertia_1, inertia_2, rolling, row, dt):  # fmt: skip
    """Type-C rolling resistance of one contact; updates row ``row`` of ``rolling``.

    fn_linear: linear normal force (N, >= 0; without one the row is released); fn_total: the
    total normal force (not used by type C); kn: normal stiffness (N/m); (nx, ny, nz): unit
    normal; (wx, wy, wz): angular velocity of body 1 relative to body 2 (rad/s), whose part
    about the normal (twisting) is left free; rolling radius R_r = R* and inertia I_r from the
    bodies (:mod:`~dragline_sim.dem.pieces`).

    Spring: M^k += -k_r dtheta_r, capped at the full mobilisation moment M_m = mu_r R_r F_n^l
    (Ai et al. eq. 11-14). Dashpot: M^d = -eta_r 2 sqrt(I_r k_r) omega_r while the spring is
    below the cap, none at full mobilisation (f = 0, eq. 16). One addition to Ai et al.: the
    dashpot is shrunk so that |M^k + M^d| never exceeds M_m (the rolling moment is a normal
    force off-centre by at most mu_r R_r). Without it, the first step of a contact that forms
    with a fast relative spin (the spring still empty) brakes with the full dashpot, which for
    a rolling sphere is a thousand times M_m.

    Returns (mx, my, mz, plastic_work, dashpot_work): the moment on body 1 (N m; body 2 takes
    minus it) and this step's dissipation (J, >= 0), booked like the shear spring's slip and
    dashpot work so that the energy balance still closes.
    """
    if not fn_linear > 0.0:  # no normal force: a spring still loaded releases its energy
        released = release_rolling_spring(p, kn, radius_1, radius_2, rolling, row)
        return 0.0, 0.0, 0.0, released, 0.0
    rolling_radius = effective_radius(radius_1, radius_2)
    mu_r = p.rolling_friction
    kr = rolling_stiffness(p, kn, rolling_radius)
    # relative rolling: the part of the relative spin about axes in the contact plane
    wn = wx * nx + wy * ny + wz * nz
    rx, ry, rz = wx - wn * nx, wy - wn * ny, wz - wn * nz
    # last step's spring moment, turned into the current contact plane keeping its size
    mx, my, mz = rolling[row, R_SPRING], rolling[row, R_SPRING + 1], rolling[row, R_SPRING + 2]
    old2 = mx * mx + my * my + mz * mz
    if old2 > 0.0:
        mn = mx * nx + my * ny + mz * nz
        mx, my, mz = mx - mn * nx, my - mn * ny, mz - mn * nz
        new2 = mx * mx + my * my + mz * mz
        if new2 > 0.0:
            s = math.sqrt(old2 / new2)
            mx, my, mz = mx * s, my * s, mz * s
    old_x, old_y, old_z = mx, my, mz
    dthx, dthy, dthz = rx * dt, ry * dt, rz * dt
    mx -= kr * dthx
    my -= kr * dthy
    mz -= kr * dthz
    limit = mu_r * rolling_radius * fn_linear
    trial2 = mx * mx + my * my + mz * mz
    plastic_work = 0.0
    mobilised = trial2 > limit * limit
    if mobilised:
        s = limit / math.sqrt(trial2)
        mx, my, mz = mx * s, my * s, mz * s
        # the part of the rotation the spring did not take up turned plastically
        px = dthx + (mx - old_x) / kr
        py = dthy + (my - old_y) / kr
        pz = dthz + (mz - old_z) / kr
        plastic_work = -0.5 * ((old_x + mx) * px + (old_y + my) * py + (old_z + mz) * pz)
    rolling[row, R_SPRING] = mx
    rolling[row, R_SPRING + 1] = my
    rolling[row, R_SPRING + 2] = mz
    cr = 0.0
    if not mobilised and p.rolling_damping_ratio != 0.0:
        inertia = rolling_inertia(inertia_1, inertia_2, mass_1, mass_2, radius_1, radius_2)
        cr = 2.0 * p.rolling_damping_ratio * math.sqrt(inertia * kr)
    dx, dy, dz = -cr * rx, -cr * ry, -cr * rz
    d2 = dx * dx + dy * dy + dz * dz
    if d2 > 0.0:
        # cap the total at the mobilisation moment: shrink the dashpot (keeping its direction,
        # so it still dissipates) to the root s of |M^k + s M^d| = M_m in [0, 1]
        md = mx * dx + my * dy + mz * dz
        m2 = mx * mx + my * my + mz * mz
        if m2 + 2.0 * md + d2 > limit * limit:
            s = (-md + math.sqrt(max(md * md - d2 * (m2 - limit * limit), 0.0))) / d2
            dx, dy, dz = dx * s, dy * s, dz * s
    dashpot_work = (
        -0.5
        * dt
        * (
            (dx + rolling[row, R_DASHPOT]) * rx
            + (dy + rolling[row, R_DASHPOT + 1]) * ry
            + (dz + rolling[row, R_DASHPOT + 2]) * rz
        )
    )
    rolling[row, R_DASHPOT] = dx
    rolling[row, R_DASHPOT + 1] = dy
    rolling[row, R_DASHPOT + 2] = dz
    return mx + dx, my + dy, mz + dz, plastic_work, dashpot_work


@piece
def type_c_rolling_energy(p, kn, radius_1, radius_2, rolling, row):
    """Energy (J) in the rolling spring of a contact with type-C rolling resistance."""
    return rolling_spring_energy(p, kn, effective_radius(radius_1, radius_2), rolling, row)


@piece
def epsd2_stiffness(ks, rolling_radius):
    """k_r = k_s R_r^2 (N m/rad), LIGGGHTS's epsd2 (``kr = kt reff^2``)."""
    return ks * rolling_radius * rolling_radius


@piece
def epsd2_rolling(p, ks, fn_total, nx, ny, nz, wx, wy, wz, radius_1, radius_2, rolling, row, dt):
    """LIGGGHTS 3.8's ``rolling_friction epsd2`` for one contact; updates row ``row``.

    ks: shear stiffness (N/m); fn_total: the total normal force (N: spring and dashpot, the
    ``Fn`` LIGGGHTS's rolling model reads; less the attraction with tangential_reduce); (nx,
    ny, nz): unit normal; (wx, wy, wz): spin of body 1 relative to body 2 (rad/s), its
    twisting part left free; rolling radius R_r = R* (R1 against a facet, as LIGGGHTS's
    walls).

    Spring: M += -k_r omega_r dt with k_r = k_s R_r^2 (:func:`epsd2_stiffness`), the last
    step's moment kept as it is (not turned into the current contact plane, as LIGGGHTS);
    capped at mu_r R_r |F_n|. No dashpot (LIGGGHTS's epsd2 has none). Returns (mx, my, mz,
    plastic_work, 0.0), the moment on body 1 (body 2 takes minus it) and the work the cap
    dissipated (J, >= 0), booked as slip like type C's.
    """
    rolling_radius = effective_radius(radius_1, radius_2)
    kr = epsd2_stiffness(ks, rolling_radius)
    wn = wx * nx + wy * ny + wz * nz
    dthx, dthy, dthz = (wx - wn * nx) * dt, (wy - wn * ny) * dt, (wz - wn * nz) * dt
    old_x, old_y = rolling[row, R_SPRING], rolling[row, R_SPRING + 1]
    old_z = rolling[row, R_SPRING + 2]
    mx, my, mz = old_x - kr * dthx, old_y - kr * dthy, old_z - kr * dthz
    limit = p.rolling_friction * rolling_radius * abs(fn_total)
    trial2 = mx * mx + my * my + mz * mz
    plastic_work = 0.0
    if trial2 > limit * limit:
        s = limit / math.sqrt(trial2)
        mx, my, mz = mx * s, my * s, mz * s
        if kr > 0.0:
            px = dthx + (mx - old_x) / kr
            py = dthy + (my - old_y) / kr
            pz = dthz + (mz - old_z) / kr
            plastic_work = -0.5 * ((old_x + mx) * px + (old_y + my) * py + (old_z + mz) * pz)
    rolling[row, R_SPRING] = mx
    rolling[row, R_SPRING + 1] = my
    rolling[row, R_SPRING + 2] = mz
    return mx, my, mz, plastic_work, 0.0


@piece
def epsd2_rolling_energy(ks, radius_1, radius_2, rolling, row):
    """Energy (J) in the epsd2 rolling spring: |M|^2 / 2 k_r."""
    kr = epsd2_stiffness(ks, effective_radius(radius_1, radius_2))
    if not kr > 0.0:
        return 0.0
    mx, my, mz = rolling[row, R_SPRING], rolling[row, R_SPRING + 1], rolling[row, R_SPRING + 2]
    return 0.5 * (mx * mx + my * my + mz * mz) / kr


@piece
def release_epsd2_spring(ks, radius_1, radius_2, rolling, row):
    """Clear the rolling row of a contact that carries no load; returns the energy the spring
    held (J), booked as slip."""
    if not rolling_row_loaded(rolling, row):
        return 0.0
    released = epsd2_rolling_energy(ks, radius_1, radius_2, rolling, row)
    for f in range(N_ROLLING):
        rolling[row, f] = 0.0
    return released


@piece
def no_rolling(p, fn_linear, fn_total, kn, nx, ny, nz, wx, wy, wz, radius_1, radius_2, mass_1,
               mass_2, inertia_1, inertia_2, rolling, row, dt):  # fmt: skip
    """A law without rolling resistance: no moment, no work."""
    return 0.0, 0.0, 0.0, 0.0, 0.0


@piece
def no_rolling_release(p, kn, radius_1, radius_2, rolling, row):
    """A law without rolling resistance has no rolling spring to release."""
    return 0.0


@piece
def no_rolling_energy(p, kn, radius_1, radius_2, rolling, row):
    return 0.0


# --- cohesion (JKR) -------------------------------------------------------------------------------


@piece
def jkr_attraction(p, overlap, radius_1, radius_2):
    """F_c = 1.5 pi Gamma R* while the bodies overlap, none once apart (Gamma =
    p.surface_energy, J/m^2). Added to the linear model's normal force it makes F_c the
    force needed to pull the contact open, as in JKR, with an equilibrium overlap F_c / k_n
    under no load."""
    if not overlap > 0.0:
        return 0.0
    return 1.5 * math.pi * p.surface_energy * effective_radius(radius_1, radius_2)


@piece
def jkr_energy(p, overlap, radius_1, radius_2):
    """Potential (J, <= 0) of the attraction at ``overlap``: -F_c overlap (part of the strain
    energy, so that the energy balance closes)."""
    return -jkr_attraction(p, overlap, radius_1, radius_2) * max(overlap, 0.0)


@piece
def no_cohesion(p, overlap, radius_1, radius_2):
    """A law without cohesion: no attraction, no potential."""
    return 0.0


# --- cohesion on the contact area (LIGGGHTS's sjkr) ----------------------------------------------


@piece
def contact_area(overlap, radius_1, radius_2):
    """Area (m^2) of the circle in which the surfaces of two overlapping spheres intersect:
    pi (S^2 - d^2)(d^2 - Q^2) / 4 d^2 with d = S - overlap the centre distance, S = R1 + R2,
    Q = R1 - R2; against a facet (R2 = inf), pi (R1^2 - d^2) with d = R1 - overlap the distance
    from the centre to the facet. (LIGGGHTS's ``cohesion_model_sjkr.h`` uses the same two.)"""
    if math.isinf(radius_2):
        d = radius_1 - overlap
        return math.pi * (radius_1 * radius_1 - d * d)
    s = radius_1 + radius_2
    q = radius_1 - radius_2
    d = s - overlap
    return 0.25 * math.pi * (s * s - d * d) * (d * d - q * q) / (d * d)


@piece
def sjkr_attraction(p, overlap, radius_1, radius_2):
    """F_c = k_c A (N): the cohesion energy density k_c = p.cohesion_energy_density (J/m^3)
    times the contact area A (:func:`contact_area`), while the bodies overlap."""
    if not overlap > 0.0:
        return 0.0
    return p.cohesion_energy_density * contact_area(overlap, radius_1, radius_2)


@piece
def sjkr_energy(p, overlap, radius_1, radius_2):
    """Potential (J, <= 0) of the attraction at ``overlap`` delta: -k_c times the integral of A
    over the overlap, in closed form: pi delta^2 (3 (S^2 - Q^2) - 4 S delta + delta^2) /
    12 (S - delta) for two spheres, pi (R1 delta^2 - delta^3 / 3) against a facet (written in
    delta, so that no large terms cancel for small overlaps)."""
    if not overlap > 0.0:
        return 0.0
    delta = overlap
    if math.isinf(radius_2):
        integral = math.pi * delta * delta * (radius_1 - delta / 3.0)
    else:
        s = radius_1 + radius_2
        four_r1r2 = 4.0 * radius_1 * radius_2  # S^2 - Q^2
        integral = (
            math.pi * delta * delta * (3.0 * four_r1r2 - 4.0 * s * delta + delta * delta)
            / (12.0 * (s - delta))
        )
    return -p.cohesion_energy_density * integral
