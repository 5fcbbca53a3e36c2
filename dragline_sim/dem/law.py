"""Compose a contact law from its pieces: one compiled law per distinct set of choices.

:func:`compose_law` picks, for each choice of a :class:`~dragline_sim.dem.contact.LawChoices`,
the piece that implements it (the tables ``NORMAL_SPRINGS``, ``FRICTION_LIMITS``, ... of
:mod:`dragline_sim.dem.pieces`), and closes the law's functions over those pieces. A choice
is thereby a compile-time constant: a law without rolling resistance has
:func:`~dragline_sim.dem.effects.no_rolling` for its moment, which returns zeros, and carries
no rolling code; nothing branches on a mode at run time. Laws are cached per configuration, in
the process (``functools.cache``) and on disk (Numba's cache, see
:func:`~dragline_sim.dem.pieces.stable_name`).

A :class:`ContactLaw` is a few functions built from the same pieces, all inlined into the loops
of :mod:`dragline_sim.dem.forces`, which call them in this order for a contact in touch:

``touch(overlap, nx, ny, nz, vx, vy, vz, radius_1, radius_2, mass_1, mass_2, p, history, row,
dt)``
    the springs and dashpots of one contact in touch (overlap > 0, m); n: unit normal from
    body 1 to body 2; v: velocity of body 2 relative to body 1 at the contact point (m/s);
    radius and mass of body 2 are inf for a facet; p: the :class:`~dragline_sim.dem.contact.
    ContactParameters`; history (M, N_HISTORY): the table whose row ``row`` is this
    contact's; dt: time step (s). Returns (fx, fy, fz, slip_work, dashpot_work, fn_linear,
    kn): the force on body 1 (N), this step's dissipation (J, >= 0), and the linear normal
    force (N) and normal stiffness (N/m) for the pieces that act after it.
``moment(p, fn_linear, kn, nx, ny, nz, wx, wy, wz, radius_1, radius_2, mass_1, mass_2,
inertia_1, inertia_2, rolling, row, dt)``
    the moment on body 1 (N m; body 2 takes minus it), from w, the spin of body 1 relative to
    body 2 (rad/s), and inertias (kg m^2, inf for a facet); rolling (M, N_ROLLING): its
    history. Returns (mx, my, mz, slip_work, dashpot_work). Zeros without rolling resistance.
    For a contact that carries a normal force (fn_linear > 0); for one that does not,
``release_moment(p, kn, radius_1, radius_2, rolling, row)``
    clears what the moment keeps and returns the energy it held (J), booked as slip.
``attraction(p, overlap, radius_1, radius_2)``
    the attraction pulling body 1 towards body 2 along n (N, >= 0), for the loop to direct.
    Zero without cohesion.
``part(p, history, rolling, row, overlap, radius_1, radius_2)``
    a contact that opened (overlap <= 0): clears its springs and returns the energy they held
    (slip_work, moment_slip_work), booked as slip (eq. 3.16).
``idle(p, history, rolling, row, gap, radius_1, radius_2)``
    a pair apart now and at the last step: records the gap (m, < 0) for eq. 3.11; returns the
    energy of a rolling spring still loaded (none in practice).
``stored_energy(p, history, rolling, row, radius_1, radius_2)``
    (spring, rolling spring, cohesion) energy (J) stored in the contact after its last
    evaluation (eq. 3.15).

The stages are separate so that a loop books the contact force before the moment and the
attraction are evaluated, in the order the engine always summed them (its results stay equal to
the bit); the forces on the two bodies are opposite, and each loop adds the lever-arm torques.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

from numba import njit

from dragline_sim.dem.contact import LawChoices
from dragline_sim.dem.effects import (
    epsd2_rolling,
    epsd2_rolling_energy,
    jkr_attraction,
    jkr_energy,
    no_cohesion,
    no_rolling,
    no_rolling_energy,
    no_rolling_release,
    release_epsd2_spring,
    release_rolling_spring,
    sjkr_attraction,
    sjkr_energy,
    type_c_rolling,
    type_c_rolling_energy,
)
from dragline_sim.dem.history import H_OVERLAP
from dragline_sim.dem.pieces import (
    FRICTION_LIMITS,
    NORMAL_DASHPOTS,
    NORMAL_SPRINGS,
    SHEAR_DASHPOTS,
    STIFFNESSES,
    contact_mass,
    dashpot_force,
    overlap_crossing,
    release_dashpot,
    release_shear_spring,
    shear_spring,
    shear_spring_energy,
    shear_spring_trial,
    split_velocity,
    stable_name,
)


@dataclass(frozen=True, eq=False)
class ContactLaw:
    """The compiled functions of one law (see the module docstring) and what it produces."""

    choices: LawChoices
    touch: Callable
    moment: Callable
    release_moment: Callable
    attraction: Callable
    part: Callable
    idle: Callable
    stored_energy: Callable
    has_moment: bool  # it returns rolling moments (else always zero)
    has_attraction: bool  # it returns an attraction (else always zero)

    @property
    def key(self) -> str:
        return self.choices.key


@dataclass(frozen=True, eq=False)
class LawSelection:
    """Laws of the boundary bodies behind one set of functions (``touch``, ``moment``,
    ``release_moment``, ``attraction``, ``part``, ``stored_energy``) that take a leading
    ``variant`` argument, the index in ``laws`` of the contact's body's law."""

    laws: tuple[ContactLaw, ...]
    touch: Callable
    moment: Callable
    release_moment: Callable
    attraction: Callable
    part: Callable
    stored_energy: Callable
    has_moment: bool
    has_attraction: bool

    @property
    def key(self) -> str:
        return "|".join(law.key for law in self.laws)


def _compile(fn: Callable, name: str) -> Callable:
    """A law function: inlined into the loop that calls it, cached under ``name``."""
    return stable_name(njit(cache=True, inline="always", error_model="numpy")(fn), name)


@functools.cache
def compose_law(choices: LawChoices) -> ContactLaw:
    """The law made of the pieces ``choices`` names (compiled when a loop first uses it)."""
    stiffness = STIFFNESSES[choices.stiffness]
    spring_force, spring_last_force, spring_release = NORMAL_SPRINGS[choices.normal_spring]
    normal_dashpot = NORMAL_DASHPOTS[choices.normal_dashpot]
    friction_limit = FRICTION_LIMITS[choices.friction_limit]
    shear_dashpot = SHEAR_DASHPOTS[choices.shear_dashpot]
    attraction, attraction_energy = COHESIONS[choices.cohesion]
    reduced = choices.cohesion_reduces_friction  # compile-time: LIGGGHTS's tangential_reduce
    if choices.rolling == "epsd2":  # its pieces take k_s: close them over the law's stiffness
        rolling_moment, rolling_release, rolling_energy = _epsd2_functions(choices.stiffness)
    else:
        rolling_moment, rolling_release, rolling_energy = ROLLINGS[choices.rolling]

    def touch(overlap, nx, ny, nz, vx, vy, vz, radius_1, radius_2, mass_1, mass_2, p, history,
              row, dt):  # fmt: skip
        previous_overlap = history[row, H_OVERLAP]
        history[row, H_OVERLAP] = overlap
        kn, ks = stiffness(p, radius_1, radius_2)
        mc = contact_mass(mass_1, mass_2)
        alpha, previous_overlap = overlap_crossing(overlap, previous_overlap)
        approach_speed, tx, ty, tz = split_velocity(nx, ny, nz, vx, vy, vz)
        fn_linear = spring_force(kn, overlap, previous_overlap, alpha, history, row)
        sx, sy, sz, old_sx, old_sy, old_sz, dsx, dsy, dsz = shear_spring_trial(
            history, row, nx, ny, nz, tx, ty, tz, alpha, ks, dt
        )
        fn_dashpot = normal_dashpot(p, mc, kn, approach_speed, fn_linear)
        fn_rest = fn_dashpot
        if reduced:  # the attraction counts in the normal force the limits read (it pulls)
            fn_rest = fn_dashpot - attraction(p, overlap, radius_1, radius_2)
        slip_limit = friction_limit(p, fn_linear, fn_rest)
        sx, sy, sz, sliding, slip_work = shear_spring(
            sx, sy, sz, old_sx, old_sy, old_sz, dsx, dsy, dsz, slip_limit, ks, history, row
        )
        cs = shear_dashpot(p, mc, ks, sliding)
        dx, dy, dz, dashpot_work = dashpot_force(
            fn_dashpot, cs, nx, ny, nz, tx, ty, tz, vx, vy, vz, history, row, dt
        )
        fx = -fn_linear * nx + sx + dx
        fy = -fn_linear * ny + sy + dy
        fz = -fn_linear * nz + sz + dz
        return fx, fy, fz, slip_work, dashpot_work, fn_linear, fn_linear + fn_rest, kn

    def part(p, history, rolling_history, row, overlap, radius_1, radius_2):
        history[row, H_OVERLAP] = overlap
        kn, ks = stiffness(p, radius_1, radius_2)
        slip_work = release_shear_spring(ks, history, row)
        release_dashpot(history, row)
        spring_release(history, row)
        moment_slip = rolling_release(p, kn, radius_1, radius_2, rolling_history, row)
        return slip_work, moment_slip

    def idle(p, history, rolling_history, row, gap, radius_1, radius_2):
        history[row, H_OVERLAP] = gap
        kn, _ = stiffness(p, radius_1, radius_2)
        return rolling_release(p, kn, radius_1, radius_2, rolling_history, row)

    def stored_energy(p, history, rolling_history, row, radius_1, radius_2):
        overlap = history[row, H_OVERLAP]
        kn, ks = stiffness(p, radius_1, radius_2)
        spring = 0.0
        if overlap > 0.0:  # else apart, or never evaluated (NaN)
            fn_linear = spring_last_force(kn, overlap, history, row)
            spring = 0.5 * fn_linear * fn_linear / kn
            spring += shear_spring_energy(ks, history, row)
        return (
            spring,
            rolling_energy(p, kn, radius_1, radius_2, rolling_history, row),
            attraction_energy(p, overlap, radius_1, radius_2),
        )

    name = f"law[{choices.key}]"
    return ContactLaw(
        choices=choices,
        touch=_compile(touch, f"{name}.touch"),
        moment=rolling_moment,
        release_moment=rolling_release,
        attraction=attraction,
        part=_compile(part, f"{name}.part"),
        idle=_compile(idle, f"{name}.idle"),
        stored_energy=_compile(stored_energy, f"{name}.stored_energy"),
        has_moment=choices.rolling != "none",
        has_attraction=choices.cohesion != "none",
    )


# each form of an effect: its pieces (cohesion: attraction, energy; rolling: moment, release,
# energy), keyed by the LawChoices value that names it
COHESIONS = {
    "none": (no_cohesion, no_cohesion),
    "jkr": (jkr_attraction, jkr_energy),
    "sjkr": (sjkr_attraction, sjkr_energy),
}
ROLLINGS = {
    "none": (no_rolling, no_rolling_release, no_rolling_energy),
    "type_c": (type_c_rolling, release_rolling_spring, type_c_rolling_energy),
}


@functools.cache
def _epsd2_functions(stiffness_choice: str) -> tuple[Callable, Callable, Callable]:
    """The epsd2 rolling pieces with the law's moment interface, reading k_s from the law's
    stiffness piece (``STIFFNESSES[stiffness_choice]``)."""
    stiffness = STIFFNESSES[stiffness_choice]

    def moment(p, fn_linear, fn_total, kn, nx, ny, nz, wx, wy, wz, radius_1, radius_2, mass_1,
               mass_2, inertia_1, inertia_2, rolling, row, dt):  # fmt: skip
        _, ks = stiffness(p, radius_1, radius_2)
        return epsd2_rolling(p, ks, fn_total, nx, ny, nz, wx, wy, wz, radius_1, radius_2,
                             rolling, row, dt)  # fmt: skip

    def release(p, kn, radius_1, radius_2, rolling, row):
        _, ks = stiffness(p, radius_1, radius_2)
        return release_epsd2_spring(ks, radius_1, radius_2, rolling, row)

    def energy(p, kn, radius_1, radius_2, rolling, row):
        _, ks = stiffness(p, radius_1, radius_2)
        return epsd2_rolling_energy(ks, radius_1, radius_2, rolling, row)

    name = f"epsd2[{stiffness_choice}]"
    return (
        _compile(moment, f"{name}.moment"),
        _compile(release, f"{name}.release"),
        _compile(energy, f"{name}.energy"),
    )


@functools.cache
def select_laws(choices: tuple[LawChoices, ...]) -> LawSelection:
    """The laws of ``choices`` behind functions that take the law's index first: with one law,
    that law's functions; with more, a chain of comparisons (each law compiled into its
    branch). For the boundary bodies, which may each have a model."""
    if not choices:
        raise ValueError("select_laws needs at least one law")
    laws = tuple(compose_law(c) for c in choices)
    name = "select[" + "|".join(c.key for c in choices) + "]"
    one = laws[0]
    if len(laws) == 1:
        functions = _only(one.touch, one.moment, one.release_moment, one.attraction, one.part,
                          one.stored_energy)  # fmt: skip
    else:
        rest = select_laws(choices[1:])
        functions = _first_or_rest(
            (one.touch, one.moment, one.release_moment, one.attraction, one.part,
             one.stored_energy),
            (rest.touch, rest.moment, rest.release_moment, rest.attraction, rest.part,
             rest.stored_energy),
        )  # fmt: skip
    touch, moment, release_moment, attraction, part, stored_energy = (
        _compile(fn, f"{name}.{fn.__name__}") for fn in functions
    )
    return LawSelection(
        laws=laws,
        touch=touch,
        moment=moment,
        release_moment=release_moment,
        attraction=attraction,
        part=part,
        stored_energy=stored_energy,
        has_moment=any(law.has_moment for law in laws),
        has_attraction=any(law.has_attraction for law in laws),
    )


def _only(law_touch, law_moment, law_release_moment, law_attraction, law_part,
          law_energy) -> tuple:  # fmt: skip
    """One law's functions, taking (and ignoring) the variant."""

    def touch(variant, overlap, nx, ny, nz, vx, vy, vz, radius_1, radius_2, mass_1, mass_2, p,
              history, row, dt):  # fmt: skip
        return law_touch(overlap, nx, ny, nz, vx, vy, vz, radius_1, radius_2, mass_1, mass_2,
                         p, history, row, dt)  # fmt: skip

    def moment(variant, p, fn_linear, fn_total, kn, nx, ny, nz, wx, wy, wz, radius_1, radius_2,
               mass_1, mass_2, inertia_1, inertia_2, rolling, row, dt):  # fmt: skip
        return law_moment(p, fn_linear, fn_total, kn, nx, ny, nz, wx, wy, wz, radius_1,
                          radius_2, mass_1, mass_2, inertia_1, inertia_2, rolling, row,
                          dt)  # fmt: skip

    def release_moment(variant, p, kn, radius_1, radius_2, rolling, row):
        return law_release_moment(p, kn, radius_1, radius_2, rolling, row)

    def attraction(variant, p, overlap, radius_1, radius_2):
        return law_attraction(p, overlap, radius_1, radius_2)

    def part(variant, p, history, rolling, row, overlap, radius_1, radius_2):
        return law_part(p, history, rolling, row, overlap, radius_1, radius_2)

    def stored_energy(variant, p, history, rolling, row, radius_1, radius_2):
        return law_energy(p, history, rolling, row, radius_1, radius_2)

    return touch, moment, release_moment, attraction, part, stored_energy


def _first_or_rest(first: tuple, rest: tuple) -> tuple:
    """Functions that call the first law's at variant 0, else the rest's at variant - 1."""
    first_touch, first_moment, first_release, first_attraction, first_part, first_energy = first
    rest_touch, rest_moment, rest_release, rest_attraction, rest_part, rest_energy = rest

    def touch(variant, overlap, nx, ny, nz, vx, vy, vz, radius_1, radius_2, mass_1, mass_2, p,
              history, row, dt):  # fmt: skip
        if variant == 0:
            return first_touch(overlap, nx, ny, nz, vx, vy, vz, radius_1, radius_2, mass_1,
                               mass_2, p, history, row, dt)  # fmt: skip
        return rest_touch(variant - 1, overlap, nx, ny, nz, vx, vy, vz, radius_1, radius_2,
                          mass_1, mass_2, p, history, row, dt)  # fmt: skip

    def moment(variant, p, fn_linear, fn_total, kn, nx, ny, nz, wx, wy, wz, radius_1, radius_2,
               mass_1, mass_2, inertia_1, inertia_2, rolling, row, dt):  # fmt: skip
        if variant == 0:
            return first_moment(p, fn_linear, fn_total, kn, nx, ny, nz, wx, wy, wz, radius_1,
                                radius_2, mass_1, mass_2, inertia_1, inertia_2, rolling, row,
                                dt)  # fmt: skip
        return rest_moment(variant - 1, p, fn_linear, fn_total, kn, nx, ny, nz, wx, wy, wz,
                           radius_1, radius_2, mass_1, mass_2, inertia_1, inertia_2, rolling,
                           row, dt)  # fmt: skip

    def release_moment(variant, p, kn, radius_1, radius_2, rolling, row):
        if variant == 0:
            return first_release(p, kn, radius_1, radius_2, rolling, row)
        return rest_release(variant - 1, p, kn, radius_1, radius_2, rolling, row)

    def attraction(variant, p, overlap, radius_1, radius_2):
        if variant == 0:
            return first_attraction(p, overlap, radius_1, radius_2)
        return rest_attraction(variant - 1, p, overlap, radius_1, radius_2)

    def part(variant, p, history, rolling, row, overlap, radius_1, radius_2):
        if variant == 0:
            return first_part(p, history, rolling, row, overlap, radius_1, radius_2)
        return rest_part(variant - 1, p, history, rolling, row, overlap, radius_1, radius_2)

    def stored_energy(variant, p, history, rolling, row, radius_1, radius_2):
        if variant == 0:
            return first_energy(p, history, rolling, row, radius_1, radius_2)
        return rest_energy(variant - 1, p, history, rolling, row, radius_1, radius_2)

    return touch, moment, release_moment, attraction, part, stored_energy
