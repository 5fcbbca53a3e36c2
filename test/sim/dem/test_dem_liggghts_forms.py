"""LIGGGHTS's forms of two effects: contact-area (SJKR) cohesion and epsd2 rolling resistance.

References, independent of the engine:
- geometry: the circle in which two spheres' surfaces intersect has radius a with
  a^2 = R1^2 - x^2, x = (d^2 + R1^2 - R2^2) / 2d from the first centre (the engine's area is
  the closed form LIGGGHTS's cohesion_model_sjkr.h uses); its potential is the integral of
  the area over the overlap (numerical quadrature, scipy);
- statics: a sphere resting on a floor with SJKR cohesion sits where k_n delta equals its
  weight plus k_c pi (2 R delta - delta^2) (root found by scipy); two spheres with cohesion
  and no gravity rest where k_n delta = k_c A(delta). (LIGGGHTS 3.8 put the floor case's
  sphere at z = 0.00499972595661898 m, the root to 1e-17 m: test/sim/peers);
- energy: the cohesion potential is part of the strain energy, so the balance closes;
- epsd2 rolling spring k_r = k_s R^2: a sphere on a floor given a small spin moves as the
  two-degree-of-freedom linear system of its centre and rotation, with the shear spring at
  the contact and the rolling spring (solved with scipy's matrix exponential); type C's
  spring (2.25 k_n mu_r^2 R^2) would give another motion;
- epsd2 limit mu_r R |F_n|: a sphere rolling on a level plane under the full moment stops
  after 0.7 v0^2 / (mu_r g), as for type C (the normal force at rest is the weight either way);
- the Coulomb limit of a sliding cohesive pair, with and without the attraction in the normal
  force it reads (LIGGGHTS's sjkr ``tangential_reduce``, off by default: a bed that LIGGGHTS
  settled for 0.1 s under k_c = 1e6 J/m^3 sank 63.5 um with it off and 148.0 um with it on,
  the engine's with it counted 147.5 um, in a scratch run of 2026-12-21).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from energy_drop import critical_step, drop_balance
from scipy.integrate import quad
from scipy.linalg import expm
from scipy.optimize import brentq

from dragline_sim.dem.boundaries import Plane
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.effects import contact_area, sjkr_energy
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.pieces import ContactParameters
from dragline_sim.errors import ConfigError

DENSITY = 2500.0  # kg/m^3
G = 9.81

pytestmark = pytest.mark.usefixtures("one_numba_thread")


def _params(**values) -> ContactParameters:
    base = dict.fromkeys(ContactParameters._fields, 0.0)
    base.update(values)
    return ContactParameters(**base)


@pytest.mark.parametrize(("r1", "r2"), [(0.005, 0.005), (0.004, 0.007), (0.01, 0.003)])
@pytest.mark.parametrize("fraction", [1e-4, 0.01, 0.2])
def test_contact_area_is_the_intersection_circle(r1: float, r2: float, fraction: float) -> None:
    overlap = fraction * min(r1, r2)
    d = r1 + r2 - overlap
    x = (d * d + r1 * r1 - r2 * r2) / (2.0 * d)
    expected = math.pi * (r1 * r1 - x * x)
    assert contact_area.py_func(overlap, r1, r2) == pytest.approx(expected, rel=1e-6)
    # against a facet: the circle where the plane cuts the sphere
    assert contact_area.py_func(overlap, r1, math.inf) == pytest.approx(
        math.pi * (r1 * r1 - (r1 - overlap) ** 2), rel=1e-12
    )


@pytest.mark.parametrize(("r1", "r2"), [(0.005, 0.005), (0.004, 0.007), (0.006, math.inf)])
@pytest.mark.parametrize("fraction", [1e-5, 0.01, 0.3])
def test_sjkr_potential_is_the_integral_of_the_attraction(r1, r2, fraction) -> None:
    k_c = 2.0e5
    overlap = fraction * r1
    integral, _ = quad(lambda s: contact_area.py_func(s, r1, r2), 0.0, overlap, epsrel=1e-12)
    p = _params(cohesion_energy_density=k_c)
    assert sjkr_energy.py_func(p, overlap, r1, r2) == pytest.approx(-k_c * integral, rel=1e-9)
    assert sjkr_energy.py_func(p, -1e-6, r1, r2) == 0.0


def _floor_sphere(model: LinearContactModel, radius: float, steps: int) -> Simulation:
    mass = 4.0 / 3.0 * math.pi * radius**3 * DENSITY
    sim = Simulation(
        [[0.0, 0.0, radius]],
        radius,
        DENSITY,
        ball_model=model,
        planes=[Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name="floor")],
        dt=0.05 * math.sqrt(mass / model.normal_stiffness),
    )
    sim.step(steps)
    return sim


def test_sphere_on_a_floor_rests_at_the_sjkr_overlap() -> None:
    """The set-up of the LIGGGHTS deck in test/sim/peers (R = 5 mm, k_n = 5e4 N/m, k_c =
    1e5 J/m^3): cohesion deepens the overlap by 6.7 %."""
    radius, kn, k_c = 0.005, 5.0e4, 1.0e5
    weight = DENSITY * 4.0 / 3.0 * math.pi * radius**3 * G
    model = LinearContactModel(
        normal_stiffness=kn, shear_stiffness=2e4, friction=0.5, normal_damping_ratio=0.5,
        cohesion_energy_density=k_c,
    )  # fmt: skip
    sim = _floor_sphere(model, radius, 20_000)
    overlap = radius - float(sim.position[0, 2])
    expected = brentq(
        lambda d: kn * d - weight - k_c * math.pi * (2 * radius * d - d * d), 0.0, radius
    )
    assert expected > 1.06 * weight / kn  # cohesion matters here
    assert overlap == pytest.approx(expected, rel=1e-6)


def test_two_spheres_rest_where_the_spring_balances_the_cohesion() -> None:
    """Unequal spheres, no gravity; k_c such that the attraction's initial slope 2 pi R* k_c
    is 1.02 k_n, so they pull together until the area has grown more slowly than the overlap
    (at an overlap of 9 % of the smaller radius)."""
    r1, r2, kn = 0.006, 0.004, 1.0e4
    r_star = r1 * r2 / (r1 + r2)
    k_c = 1.02 * kn / (2.0 * math.pi * r_star)
    model = LinearContactModel(
        normal_stiffness=kn, friction=0.5, normal_damping_ratio=0.5, cohesion_energy_density=k_c
    )
    mass = 4.0 / 3.0 * math.pi * r2**3 * DENSITY
    sim = Simulation(
        [[0.0, 0.0, 0.0], [r1 + r2 - 1e-6, 0.0, 0.0]],
        np.array([r1, r2]),
        DENSITY,
        ball_model=model,
        gravity=(0.0, 0.0, 0.0),
        dt=0.05 * math.sqrt(mass / kn),
    )
    sim.step(30_000)
    overlap = r1 + r2 - float(np.linalg.norm(sim.position[1] - sim.position[0]))
    expected = brentq(
        lambda d: kn * d - k_c * contact_area.py_func(d, r1, r2), 1e-9 * r2, 0.9 * r2
    )
    assert overlap == pytest.approx(expected, rel=1e-4)
    np.testing.assert_allclose(np.abs(sim.velocity).max(), 0.0, atol=1e-9)


def test_energy_balance_closes_with_sjkr_cohesion() -> None:
    model = LinearContactModel(
        normal_stiffness=1.0e4,
        friction=0.5,
        normal_damping_ratio=0.3,
        shear_damping_ratio=0.3,
        cohesion_energy_density=2.0e5,  # slope 2 pi R k_c ~ 0.6 k_n at R = 5 mm
    )
    worst, dissipated = drop_balance(model, 0.05 * critical_step(1.0e4))
    assert dissipated > 0.0
    assert worst < 0.01 * dissipated, f"balance off by {worst / dissipated:.2%} of dissipation"


def _epsd2(mu_r: float, **extra) -> LinearContactModel:
    kn = 1.0e6
    return LinearContactModel(
        normal_stiffness=kn, shear_stiffness=0.4 * kn, friction=0.8, normal_damping_ratio=0.7,
        rolling_friction=mu_r, rolling_model="epsd2", **extra,
    )  # fmt: skip


def test_small_spin_follows_the_two_spring_system_of_epsd2() -> None:
    """Centre x and rotation theta about y: m x'' = -k_s (x - R theta), I theta'' = k_s R
    (x - R theta) - k_r theta, k_r = k_s R^2; the sphere starts at rest with spin w0 small
    enough that the rolling moment stays below mu_r R m g (no slip, no mobilisation)."""
    radius, w0, mu_r = 0.01, 0.02, 0.5
    model = _epsd2(mu_r, shear_damping_ratio=0.0)
    mass = 4.0 / 3.0 * math.pi * radius**3 * DENSITY
    inertia = 0.4 * mass * radius**2
    kn, ks = model.normal_stiffness, model.shear_stiffness
    overlap = mass * G / kn
    sim = Simulation(
        [[0.0, 0.0, radius - overlap]],
        radius,
        DENSITY,
        ball_model=model,
        spin=[[0.0, w0, 0.0]],
        planes=[Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name="floor")],
        dt=0.02 * math.sqrt(mass / kn),
    )
    lever = radius - overlap
    kr = ks * radius**2
    stiffness = np.array([[ks, -ks * lever], [-ks * lever, ks * lever**2 + kr]])
    system = np.zeros((4, 4))
    system[:2, 2:] = np.eye(2)
    system[2:, :2] = -np.diag([1 / mass, 1 / inertia]) @ stiffness
    period = 2 * math.pi / math.sqrt(np.linalg.eigvals(-system[2:, :2]).real.min())
    worst, amplitude = 0.0, 0.0
    chunk = 50
    for _ in range(int(2.0 * period / (chunk * sim.dt))):
        sim.step(chunk)
        state = expm(system * sim.time) @ np.array([0.0, 0.0, 0.0, w0])
        worst = max(worst, abs(sim.spin[0, 1] - state[3]), abs(sim.velocity[0, 0] - state[2]))
        amplitude = max(amplitude, abs(state[3]))
        assert kr * abs(state[1]) < 0.5 * mu_r * radius * mass * G  # below the limit
    assert amplitude > 0.5 * w0
    assert worst < 0.02 * w0, f"off the linear system by {worst / w0:.2%} of the start spin"


@pytest.mark.parametrize(("mu_r", "v0"), [(0.1, 0.5), (0.3, 0.8)])
def test_epsd2_rolling_sphere_stops_at_the_analytic_distance(mu_r: float, v0: float) -> None:
    radius = 0.01
    model = _epsd2(mu_r, shear_damping_ratio=0.7)
    mass = 4.0 / 3.0 * math.pi * radius**3 * DENSITY
    overlap = mass * G / model.normal_stiffness
    sim = Simulation(
        [[0.0, 0.0, radius - overlap]],
        radius,
        DENSITY,
        ball_model=model,
        velocity=[[v0, 0.0, 0.0]],
        spin=[[0.0, v0 / radius, 0.0]],
        planes=[Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name="floor")],
        dt=0.1 * math.sqrt(mass / model.normal_stiffness),
    )
    expected = 0.7 * v0**2 / (mu_r * G)
    sim.step(int(1.3 * (2 * expected / v0) / sim.dt))
    assert float(np.linalg.norm(sim.velocity[0])) < 0.01 * v0
    assert float(sim.position[0, 0]) == pytest.approx(expected, rel=0.03)


def test_energy_balance_closes_with_epsd2_rolling_and_sjkr() -> None:
    kn = 1.0e4
    model = LinearContactModel(
        normal_stiffness=kn, shear_stiffness=0.4 * kn, friction=0.5, normal_damping_ratio=0.3,
        shear_damping_ratio=0.3, rolling_friction=0.2, rolling_model="epsd2",
        cohesion_energy_density=1.0e5,
    )  # fmt: skip
    worst, dissipated = drop_balance(model, 0.05 * critical_step(kn))
    assert dissipated > 0.0
    assert worst < 0.01 * dissipated, f"balance off by {worst / dissipated:.2%} of dissipation"


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ({"cohesion_energy_density": -1.0}, "cohesion_energy_density"),
        ({"cohesion_energy_density": math.nan}, "cohesion_energy_density"),
        ({"cohesion_energy_density": 1e5, "surface_energy": 1.0}, "one form of cohesion"),
        ({"rolling_model": "epsd"}, "rolling_model"),
        ({"rolling_model": "epsd2", "rolling_damping_ratio": 0.3}, "no rolling dashpot"),
    ],
)
def test_invalid_forms_are_refused(bad: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        LinearContactModel(normal_stiffness=1e4, **bad)


def test_each_form_is_its_own_law() -> None:
    base = {"normal_stiffness": 1e4, "rolling_friction": 0.1}
    keys = {
        LinearContactModel(**base).choices.key,
        LinearContactModel(**base, rolling_model="epsd2").choices.key,
        LinearContactModel(**base, surface_energy=1.0).choices.key,
        LinearContactModel(**base, cohesion_energy_density=1e5).choices.key,
    }
    assert len(keys) == 4
    # the forms that were the only ones keep their names (cache entries, run digests)
    assert LinearContactModel(**base, surface_energy=1.0).choices.key.endswith("rolling-cohesion")


@pytest.mark.parametrize("reduced", [False, True])
def test_the_friction_limit_reads_the_cohesion_only_when_asked(reduced: bool) -> None:
    """A sliding pair under SJKR cohesion: the Coulomb force is mu |F_n^l + F_n^d| (LIGGGHTS's
    default, ``tangential_reduce off``) or mu |F_n^l + F_n^d - F_c| (``tangential_reduce on``,
    our ``cohesion_reduces_friction``)."""
    from dragline_sim.dem import history, law

    r, kn, k_c, mu, overlap = 0.005, 5.0e4, 1.0e6, 0.5, 1e-5
    model = LinearContactModel(
        normal_stiffness=kn, shear_stiffness=2e4, friction=mu, friction_limit="total",
        shear_dashpot="slip_cut", cohesion_energy_density=k_c, cohesion_reduces_friction=reduced,
    )  # fmt: skip
    contact = law.compose_law(model.choices)
    table = history.CONTACT_HISTORY.new(1)
    mass = DENSITY * 4.0 / 3.0 * math.pi * r**3
    fx, fy, _, slip, _, fn, fn_total, _ = contact.touch(
        overlap, 0.0, 0.0, 1.0, 10.0, 0.0, 0.0, r, r, mass, mass, model.parameters(), table, 0,
        1e-4,
    )  # fmt: skip
    attraction = k_c * contact_area.py_func(overlap, r, r)
    expected_normal = kn * overlap - (attraction if reduced else 0.0)
    assert fn == pytest.approx(kn * overlap) and fn_total == pytest.approx(expected_normal)
    assert math.hypot(fx, fy) == pytest.approx(mu * expected_normal, rel=1e-9)
    assert slip > 0.0
