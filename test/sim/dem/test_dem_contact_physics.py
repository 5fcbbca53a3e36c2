"""Single-contact physics of the linear model (thesis 3.7-3.22) against closed-form mechanics.

References, independent of the engine:
- a linear spring-dashpot oscillator (m_c x'' + c x' + k_n x = 0, c = 2 beta sqrt(m_c k_n)):
  restitution exp(-pi beta / sqrt(1 - beta^2)), contact duration pi / (omega sqrt(1 - beta^2));
- the same oscillator with the force clipped at zero ("no-tension"), integrated by scipy;
- rigid-body rolling and sliding on an incline (a = 5/7 g sin(theta) iff tan(theta) <= 7/2 mu);
- impulse analysis of oblique impact (Maw, Barber & Fawcett 1976; Chung & Ooi 2011, test 4).

Every run picks dt explicitly (about contact time / 500 for impacts) and has no gravity unless the
test needs it. Tiny systems run on one Numba thread: a thread pool only adds synchronisation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dragline_sim.dem.boundaries import Plane
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation

DENSITY = 2500.0  # kg/m^3
KN = 1.0e5  # N/m, normal stiffness of the impact tests


pytestmark = pytest.mark.usefixtures("one_numba_thread")


def _sphere_mass(radius: float, density: float = DENSITY) -> float:
    return 4.0 / 3.0 * math.pi * radius**3 * density


def _analytic_restitution(beta: float) -> float:
    return math.exp(-math.pi * beta / math.sqrt(1.0 - beta * beta))


def _analytic_duration(beta: float, stiffness: float, contact_mass: float) -> float:
    omega = math.sqrt(stiffness / contact_mass)
    return math.pi / (omega * math.sqrt(1.0 - beta * beta))


def _crossings(time: np.ndarray, overlap: np.ndarray) -> list[float]:
    """Times (s) at which the overlap changes sign, by linear interpolation between steps."""
    sign = np.signbit(overlap)
    idx = np.flatnonzero(sign[1:] != sign[:-1])
    return [
        float(time[k] - overlap[k] * (time[k + 1] - time[k]) / (overlap[k + 1] - overlap[k]))
        for k in idx
    ]


def _ball_ball_impact(
    model: LinearContactModel, radii: tuple[float, float], speed: float, dt: float, steps: int
):
    """Head-on impact along x at relative speed ``speed`` (m/s), centre of mass at rest.

    Returns (time (S,), overlap (S,), final velocities (2, 3), masses (2,)).
    """
    r1, r2 = radii
    m1, m2 = _sphere_mass(r1), _sphere_mass(r2)
    gap = 20.0 * speed * dt
    position = np.array([[0.0, 0.0, 0.0], [r1 + r2 + gap, 0.0, 0.0]])
    velocity = np.array([[speed * m2 / (m1 + m2), 0, 0], [-speed * m1 / (m1 + m2), 0, 0]])
    sim = Simulation(
        position,
        np.array([r1, r2]),
        DENSITY,
        ball_model=model,
        velocity=velocity,
        gravity=(0.0, 0.0, 0.0),
        dt=dt,
    )
    time = np.empty(steps)
    overlap = np.empty(steps)
    for k in range(steps):
        sim.step()
        time[k] = sim.time
        overlap[k] = r1 + r2 - np.linalg.norm(sim.position[1] - sim.position[0])
    return time, overlap, sim.velocity.copy(), sim.mass.copy()


def _ball_plane_impact(
    model: LinearContactModel,
    radius: float,
    speed: float,
    dt: float,
    steps: int,
    record_plane_force: bool = False,
):
    """A sphere moving down at ``speed`` onto the plane z = 0 (normal +z), no gravity.

    Returns (time (S,), overlap (S,), final velocity (3,), plane normal force (S,) or None); the
    plane force is the z-component of what the sphere exerts on the plane (< 0: compression).
    """
    gap = 20.0 * speed * dt
    position = np.array([[0.0, 0.0, radius + gap]])
    velocity = np.array([[0.0, 0.0, -speed]])
    floor = Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name="floor")
    sim = Simulation(
        position,
        radius,
        DENSITY,
        ball_model=model,
        velocity=velocity,
        planes=[floor],
        gravity=(0.0, 0.0, 0.0),
        dt=dt,
    )
    time = np.empty(steps)
    overlap = np.empty(steps)
    plane_force = np.empty(steps) if record_plane_force else None
    for k in range(steps):
        sim.step()
        time[k] = sim.time
        overlap[k] = radius - sim.position[0, 2]
        if plane_force is not None:
            plane_force[k] = sim.boundary_forces()["floor"][0][2]
    return time, overlap, sim.velocity[0].copy(), plane_force


def _impact_model(beta: float, **kwargs) -> LinearContactModel:
    return LinearContactModel(
        normal_stiffness=KN, shear_stiffness=0.0, friction=0.0, normal_damping_ratio=beta, **kwargs
    )


# --- 1, 2: restitution and contact duration of a damped linear contact --------------------------
@pytest.mark.parametrize("beta", [0.05, 0.2, 0.5])
def test_ball_ball_restitution_and_duration_match_damped_oscillator(beta: float) -> None:
    """Reference: the damped linear oscillator with the reduced mass m_c = m1 m2 / (m1 + m2).

    Unequal spheres, so that the thesis's dimensionless m1 / (m1 + m2) (eq. 3.14) would fail.
    """
    radii = (0.01, 0.015)
    m1, m2 = _sphere_mass(radii[0]), _sphere_mass(radii[1])
    mc = m1 * m2 / (m1 + m2)
    duration = _analytic_duration(beta, KN, mc)
    dt = duration / 500.0
    speed = 0.1
    time, overlap, velocity, mass = _ball_ball_impact(_impact_model(beta), radii, speed, dt, 600)

    start, end = _crossings(time, overlap)
    restitution = (velocity[1, 0] - velocity[0, 0]) / speed
    assert restitution == pytest.approx(_analytic_restitution(beta), rel=0.01)
    assert end - start == pytest.approx(duration, rel=0.01)
    # momentum is exchanged, not created
    assert mass @ velocity[:, 0] == pytest.approx(0.0, abs=1e-12 * mass.sum() * speed)


@pytest.mark.parametrize("beta", [0.05, 0.2, 0.5])
def test_ball_plane_restitution_and_duration_match_damped_oscillator(beta: float) -> None:
    """Reference: the damped linear oscillator with m_c = m (ball-facet, eq. 3.14)."""
    radius = 0.01
    mass = _sphere_mass(radius)
    duration = _analytic_duration(beta, KN, mass)
    dt = duration / 500.0
    speed = 0.1
    time, overlap, velocity, _ = _ball_plane_impact(_impact_model(beta), radius, speed, dt, 600)

    start, end = _crossings(time, overlap)
    assert velocity[2] / speed == pytest.approx(_analytic_restitution(beta), rel=0.01)
    assert end - start == pytest.approx(duration, rel=0.01)


# --- 3: no-tension normal dashpot --------------------------------------------------------------
def _no_tension_restitution(beta: float, stiffness: float, mass: float) -> float:
    """Restitution of m x'' = -max(k x + c x', 0) from x = 0, x' = 1 until x = 0 (scipy)."""
    c = 2.0 * beta * math.sqrt(mass * stiffness)

    def rhs(_t, y):
        return [y[1], -max(stiffness * y[0] + c * y[1], 0.0) / mass]

    def separated(_t, y):
        return y[0]

    separated.terminal = True
    separated.direction = -1
    t_end = 10.0 * math.pi * math.sqrt(mass / stiffness)
    solution = solve_ivp(
        rhs,
        (0.0, t_end),
        [0.0, 1.0],
        events=separated,
        rtol=1e-10,
        atol=1e-14,
        max_step=t_end / 2000.0,
    )
    return -float(solution.y_events[0][0][1])


def test_no_tension_dashpot_never_pulls_and_raises_restitution() -> None:
    """The force on the plane stays compressive with "no_tension"; the full dashpot pulls at the
    end of the rebound. Reference restitution: the clipped oscillator integrated by scipy.

    Expected direction: clipping removes the attractive end of the force pulse, so less energy
    is dissipated than with the full dashpot, and restitution is higher.
    """
    beta = 0.5
    radius = 0.01
    mass = _sphere_mass(radius)
    dt = _analytic_duration(beta, KN, mass) / 500.0
    speed = 0.1
    full = _ball_plane_impact(_impact_model(beta), radius, speed, dt, 600, True)
    clipped = _ball_plane_impact(
        _impact_model(beta, normal_dashpot="no_tension"), radius, speed, dt, 600, True
    )
    peak = -full[3].min()
    # the ball pushes the plane down (force z < 0); tension would be z > 0
    assert full[3].max() > 0.05 * peak, "full-normal dashpot should pull before separation"
    assert clipped[3].max() <= 1e-12 * peak
    e_full = full[2][2] / speed
    e_clipped = clipped[2][2] / speed
    assert e_clipped > e_full + 0.05
    assert e_clipped == pytest.approx(_no_tension_restitution(beta, KN, mass), rel=0.01)


# --- 4: incremental and absolute normal springs ------------------------------------------------
def test_incremental_and_absolute_normal_springs_agree_for_an_elastic_impact() -> None:
    """Reference: for beta = 0 both forms give F = k_n U_n (eq. 3.12) and restitution 1."""
    radius = 0.01
    mass = _sphere_mass(radius)
    dt = _analytic_duration(0.0, KN, mass) / 500.0
    runs = {}
    for spring in ("absolute", "incremental"):
        model = _impact_model(0.0, normal_spring=spring)
        runs[spring] = (
            _ball_plane_impact(model, radius, 0.1, dt, 600),
            _ball_ball_impact(model, (radius, radius), 0.1, dt, 600),
        )
    for (plane_a, pair_a), (plane_b, pair_b) in [(runs["absolute"], runs["incremental"])]:
        np.testing.assert_allclose(plane_b[1], plane_a[1], rtol=0, atol=1e-12 * radius)
        np.testing.assert_allclose(pair_b[1], pair_a[1], rtol=0, atol=1e-12 * radius)
        assert plane_b[2][2] / 0.1 == pytest.approx(1.0, abs=1e-3)
        assert (pair_b[2][1, 0] - pair_b[2][0, 0]) / 0.1 == pytest.approx(1.0, abs=1e-3)


# --- 5: a sphere on an incline -----------------------------------------------------------------
INCLINE_FRICTION = 0.2  # rolling without slip iff tan(theta) <= 3.5 * 0.2 = 0.7 (35.0 deg)


def _incline_run(theta_deg: float, duration: float = 0.2, transient: float = 0.02):
    """A sphere released at its equilibrium overlap on a plane tilted by theta about y.

    Returns (acceleration along the slope (m/s^2) from a quadratic fit after ``transient``,
    contact-point slip acceleration (m/s^2) from a linear fit, g).
    """
    g = 9.81
    theta = math.radians(theta_deg)
    radius = 0.01
    mass = _sphere_mass(radius)
    kn = 1.0e6  # equilibrium overlap m g cos(theta) / kn ~ 1e-7 m = 1e-5 R
    model = LinearContactModel(
        normal_stiffness=kn,
        shear_stiffness=kn,
        friction=INCLINE_FRICTION,
        normal_damping_ratio=0.7,
        shear_damping_ratio=0.7,
        shear_dashpot="slip_cut",
    )
    normal = np.array([math.sin(theta), 0.0, math.cos(theta)])
    downhill = np.array([math.cos(theta), 0.0, -math.sin(theta)])
    overlap = mass * g * math.cos(theta) / kn
    position = ((radius - overlap) * normal)[None, :]
    slope = Plane(point=(0.0, 0.0, 0.0), normal=normal, name="slope")
    dt = 0.1 * math.sqrt(mass / kn)
    sim = Simulation(
        position, radius, DENSITY, ball_model=model, planes=[slope], gravity=(0.0, 0.0, -g), dt=dt
    )
    times, along, slip = [], [], []
    chunk = 50
    for _ in range(int(duration / (chunk * dt))):
        sim.step(chunk)
        if sim.time < transient:
            continue
        contact_velocity = sim.velocity[0] + np.cross(sim.spin[0], -radius * normal)
        times.append(sim.time)
        along.append(sim.position[0] @ downhill)
        slip.append(contact_velocity @ downhill)
    times = np.array(times)
    acceleration = 2.0 * np.polyfit(times, np.array(along), 2)[0]
    slip_acceleration = np.polyfit(times, np.array(slip), 1)[0]
    return acceleration, slip_acceleration, g


@pytest.mark.parametrize("theta_deg", [15.0, 25.0, 33.0])
def test_sphere_rolls_without_slip_below_the_friction_angle(theta_deg: float) -> None:
    """Reference: rolling without slip, a = 5/7 g sin(theta), needs tan(theta) <= 7/2 mu."""
    assert math.tan(math.radians(theta_deg)) <= 3.5 * INCLINE_FRICTION
    acceleration, slip_acceleration, g = _incline_run(theta_deg)
    expected = 5.0 / 7.0 * g * math.sin(math.radians(theta_deg))
    assert acceleration == pytest.approx(expected, rel=0.01)
    assert abs(slip_acceleration) < 1e-3 * expected


@pytest.mark.parametrize("theta_deg", [37.0, 45.0, 60.0])
def test_sphere_slides_above_the_friction_angle(theta_deg: float) -> None:
    """Reference: sliding, a = g (sin(theta) - mu cos(theta)) for tan(theta) > 7/2 mu; the
    contact point then slips with acceleration a - 5/2 mu g cos(theta)."""
    theta = math.radians(theta_deg)
    assert math.tan(theta) > 3.5 * INCLINE_FRICTION
    acceleration, slip_acceleration, g = _incline_run(theta_deg)
    mu = INCLINE_FRICTION
    expected = g * (math.sin(theta) - mu * math.cos(theta))
    assert acceleration == pytest.approx(expected, rel=0.01)
    assert slip_acceleration == pytest.approx(expected - 2.5 * mu * g * math.cos(theta), rel=0.01)


# --- 6: oblique impact, Chung & Ooi (2011) test 4 ----------------------------------------------
# Their alumina sphere: R = 2.5 mm, density 4000 kg/m^3, mu = 0.092, e = 0.98, resultant speed
# 3.9 m/s at incident angles (from the wall normal) 5..85 deg. Their Hertz-Mindlin contact is
# replaced by our linear one: k_n = 1e7 N/m (peak overlap ~0.8 % of R) and k_s = 2/7 k_n
# (stiffness_ratio 3.5), no shear damping, beta_n from e by the oscillator formula.
CO_RADIUS = 0.0025
CO_DENSITY = 4000.0
CO_FRICTION = 0.092
CO_RESTITUTION = 0.98
CO_SPEED = 3.9
CO_KN = 1.0e7


def _oblique_impact(theta_deg: float):
    """(v_t' / v_t, omega' R / v_n, v_n' / v_n) after an impact on the plane z = 0."""
    log_e = math.log(CO_RESTITUTION)
    beta = -log_e / math.sqrt(math.pi**2 + log_e**2)
    model = LinearContactModel(
        normal_stiffness=CO_KN, stiffness_ratio=3.5, friction=CO_FRICTION, normal_damping_ratio=beta
    )
    theta = math.radians(theta_deg)
    vt, vn = CO_SPEED * math.sin(theta), CO_SPEED * math.cos(theta)
    mass = _sphere_mass(CO_RADIUS, CO_DENSITY)
    duration = _analytic_duration(beta, CO_KN, mass)
    dt = duration / 500.0
    gap = 10.0 * vn * dt
    sim = Simulation(
        np.array([[0.0, 0.0, CO_RADIUS + gap]]),
        CO_RADIUS,
        CO_DENSITY,
        ball_model=model,
        velocity=np.array([[vt, 0.0, -vn]]),
        planes=[Plane(point=(0, 0, 0), normal=(0, 0, 1), name="wall")],
        gravity=(0.0, 0.0, 0.0),
        dt=dt,
    )
    sim.step(int((duration + 2.0 * gap / vn) / dt) + 20)
    assert sim.position[0, 2] > CO_RADIUS, "the sphere should have left the wall"
    return (sim.velocity[0, 0] / vt, sim.spin[0, 1] * CO_RADIUS / vn, sim.velocity[0, 2] / vn)


def _stick_slip_threshold() -> float:
    """tan(theta) above which the linear contact with k_s / k_n = 2/7 slides (see below)."""
    return 3.5 * CO_FRICTION


def _rigid_body_threshold() -> float:
    """tan(theta) above which a rigid-body Coulomb impact never stops the contact point."""
    return 3.5 * CO_FRICTION * (1.0 + CO_RESTITUTION)


@pytest.mark.parametrize("theta_deg", [20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0])
def test_oblique_impact_sliding_regime(theta_deg: float) -> None:
    """Reference: with the shear spring at the Coulomb limit throughout, the tangential impulse
    is mu (1 + e) m v_n, so v_t' = v_t - mu (1 + e) v_n and omega' R = 5/2 mu (1 + e) v_n.

    For k_s / k_n = 2/7 the slip condition k_s v_cp(t) >= mu k_n v_n(t) reduces (undamped
    normal, v_cp = v_t - 7/2 mu v_n (1 - cos wt), v_n(t) = v_n cos wt) to tan(theta) >= 7/2 mu
    at every instant, so the contact slides throughout for all tan(theta) > 7/2 mu: also between
    7/2 mu and the rigid-body threshold 7/2 mu (1 + e) (20-30 deg here), where the spring stays at
    the limit while it unloads.
    """
    assert math.tan(math.radians(theta_deg)) > _stick_slip_threshold()
    tangential, spin, normal = _oblique_impact(theta_deg)
    theta = math.radians(theta_deg)
    impulse = CO_FRICTION * (1.0 + CO_RESTITUTION)  # per unit m v_n
    assert normal == pytest.approx(CO_RESTITUTION, rel=0.002)
    assert tangential == pytest.approx(1.0 - impulse / math.tan(theta), rel=0.02)
    assert spin == pytest.approx(2.5 * impulse, rel=0.02)


@pytest.mark.parametrize("theta_deg", [5.0, 10.0, 15.0])
def test_oblique_impact_sticking_regime(theta_deg: float) -> None:
    """Reference: with k_s / k_n = 2/7 the tangential contact oscillation (effective mass 2/7 m
    for a solid sphere) has the period of the normal one, and |F_s| / F_n = 2/7 tan(theta) stays
    constant, so for tan(theta) < 7/2 mu the contact sticks throughout and the contact-point
    tangential velocity is exactly reversed (Maw, Barber & Fawcett 1976, the k_s/k_n = 2/7 case):
    v_t' = 3/7 v_t and omega' R = 10/7 v_t."""
    assert math.tan(math.radians(theta_deg)) < _stick_slip_threshold()
    tangential, spin, _ = _oblique_impact(theta_deg)
    tan_theta = math.tan(math.radians(theta_deg))
    assert tangential == pytest.approx(3.0 / 7.0, rel=0.02)
    assert spin / tan_theta == pytest.approx(10.0 / 7.0, rel=0.02)


def test_oblique_impact_transition_angles_separate_the_regimes() -> None:
    """Two thresholds, tan(theta) = 7/2 mu and 7/2 mu (1 + e):
    - across 7/2 mu the tangential impulse jumps from the sticking 4/7 m v_t (below the full
      sliding impulse) to mu (1 + e) m v_n;
    - across 7/2 mu (1 + e) (Chung & Ooi's sliding limit) the contact point leaves the wall
      moving backwards (sticking-like recoil, v_t' < omega' R) below, forwards above, with
      v_t' - omega' R = v_t - 7/2 mu (1 + e) v_n.
    """
    sliding_impulse = CO_FRICTION * (1.0 + CO_RESTITUTION)
    impulse, exit_slip = {}, {}
    for name, tan_theta in [
        ("stick", 0.85 * _stick_slip_threshold()),
        ("slide", 1.15 * _stick_slip_threshold()),
        ("below_rigid", 0.9 * _rigid_body_threshold()),
        ("above_rigid", 1.1 * _rigid_body_threshold()),
    ]:
        tangential, spin, _ = _oblique_impact(math.degrees(math.atan(tan_theta)))
        impulse[name] = (1.0 - tangential) * tan_theta / sliding_impulse
        exit_slip[name] = tangential * tan_theta - spin  # (v_t' - omega' R) / v_n
        if name != "stick":
            expected = tan_theta - 3.5 * sliding_impulse
            assert exit_slip[name] == pytest.approx(expected, abs=0.02 * tan_theta)
    stick_tan = 0.85 * _stick_slip_threshold()
    assert impulse["stick"] == pytest.approx(4.0 / 7.0 * stick_tan / sliding_impulse, rel=0.02)
    assert impulse["stick"] < 0.9
    assert impulse["slide"] == pytest.approx(1.0, rel=0.02)
    assert exit_slip["stick"] == pytest.approx(-stick_tan, rel=0.02)
    assert exit_slip["below_rigid"] < 0.0 < exit_slip["above_rigid"]
