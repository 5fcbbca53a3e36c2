"""Type-C rolling resistance (Ai et al. 2011) against closed-form mechanics and its expected trend.

References, independent of the engine:
- a sphere rolling without slip on a level plane, braked by the full mobilisation moment
  M = mu_r R m g, decelerates at a = M R / (I + m R^2) = mu_r g / 1.4 (I = 0.4 m R^2), so it
  stops after s = v0^2 / 2a = 0.7 v0^2 / (mu_r g);
- below full mobilisation the moment is a spring on the relative rotation: a sphere given a
  small spin keeps |M| <= mu_r R F_n and comes back to rest without creeping on;
- energy: the rolling spring, its plastic rotation and its dashpot are booked so that the
  engine's balance (kinetic + potential + strain + slip + dashpot - boundary work) still closes;
- a poured heap stands steeper with rolling resistance than without (Ai et al. 2011, fig. 11;
  Zhou et al. 2002): the trend, not a number, since the angle also depends on packing and size.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from energy_drop import critical_step, drop_balance

from dragline_sim.dem.boundaries import Plane, box_walls
from dragline_sim.dem.contact import N_ROLLING, LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.errors import ConfigError

DENSITY = 2500.0  # kg/m^3
G = 9.81

pytestmark = pytest.mark.usefixtures("one_numba_thread")


def _rolling_sphere(mu_r: float, v0: float, duration: float, eta_r: float = 0.3):
    """A sphere (R = 1 cm) on a level plane at its equilibrium overlap, rolling along +x at v0
    without slip. Returns (times, x positions, speeds, sim)."""
    radius = 0.01
    mass = 4.0 / 3.0 * math.pi * radius**3 * DENSITY
    kn = 1.0e6  # equilibrium overlap m g / kn ~ 1e-7 m: the lever arm is R to 1e-5
    model = LinearContactModel(
        normal_stiffness=kn,
        shear_stiffness=kn,
        friction=0.5,
        normal_damping_ratio=0.7,
        shear_damping_ratio=0.7,
        rolling_friction=mu_r,
        rolling_damping_ratio=eta_r,
    )
    overlap = mass * G / kn
    sim = Simulation(
        [[0.0, 0.0, radius - overlap]],
        radius,
        DENSITY,
        ball_model=model,
        velocity=[[v0, 0.0, 0.0]],
        spin=[[0.0, v0 / radius, 0.0]],
        planes=[Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name="floor")],
        dt=0.1 * math.sqrt(mass / kn),
    )
    times, xs, speeds = [], [], []
    chunk = 200
    for _ in range(int(duration / (chunk * sim.dt))):
        sim.step(chunk)
        times.append(sim.time)
        xs.append(sim.position[0, 0])
        speeds.append(np.linalg.norm(sim.velocity[0]))
    return np.array(times), np.array(xs), np.array(speeds), sim


@pytest.mark.parametrize(("mu_r", "v0"), [(0.1, 0.5), (0.3, 0.8)])
def test_rolling_sphere_stops_at_the_analytic_distance(mu_r: float, v0: float) -> None:
    """Reference: s = 0.7 v0^2 / (mu_r g), reached at t = 1.4 v0 / (mu_r g)."""
    stop_time = 1.4 * v0 / (mu_r * G)
    times, xs, speeds, _ = _rolling_sphere(mu_r, v0, 1.5 * stop_time)
    expected = 0.7 * v0**2 / (mu_r * G)
    assert xs.max() == pytest.approx(expected, rel=0.01)
    # the deceleration is the constant mu_r g / 1.4 until the stop: v falls linearly
    rolling = times < 0.8 * stop_time
    slope = np.polyfit(times[rolling], speeds[rolling], 1)[0]
    assert slope == pytest.approx(-mu_r * G / 1.4, rel=0.01)
    # and then it stays where it stopped (the spring holds it; no creep, no roll-back)
    assert np.ptp(xs[times > 1.1 * stop_time]) < 1e-4 * expected
    assert speeds[-1] < 1e-3 * v0


def test_without_rolling_resistance_the_sphere_rolls_on() -> None:
    """The same sphere with mu_r = 0 keeps its speed (the linear model alone has no moment
    against pure rolling): the stop above is the rolling resistance's doing."""
    times, xs, speeds, _ = _rolling_sphere(0.0, 0.5, 0.2, eta_r=0.0)
    assert speeds[-1] == pytest.approx(0.5, rel=1e-3)
    assert xs[-1] == pytest.approx(0.5 * times[-1], rel=1e-2)


def _heap_angle(mu_r: float) -> float:
    """Pour a column of 360 spheres (R = 4-5 mm) onto a rough floor; the heap's angle (deg)
    from the height of its top and the radius holding 90 % of its spheres."""
    rng = np.random.default_rng(3)
    r_min, r_max = 0.004, 0.005
    spacing = 2.05 * r_max
    grid = np.array([(i, j, k) for k in range(40) for j in range(3) for i in range(3)], float)
    position = (grid - [1.0, 1.0, 0.0]) * spacing + [0.0, 0.0, r_max + 0.001]
    position[:, :2] += rng.uniform(-0.02, 0.02, (len(position), 2)) * r_max
    radius = rng.uniform(r_min, r_max, len(position))
    kn = 2.0e3
    model = LinearContactModel(
        normal_stiffness=kn,
        friction=0.5,
        normal_damping_ratio=0.5,
        shear_damping_ratio=0.5,
        rolling_friction=mu_r,
        rolling_damping_ratio=0.3,
    )
    sim = Simulation(
        position,
        radius,
        DENSITY,
        ball_model=model,
        planes=box_walls((-0.2, -0.2, 0.0), (0.2, 0.2, 1.0)),
        time_step_safety=0.1,
    )
    for _ in range(40):
        sim.step(2000)
        if sim.max_speed() < 0.005 and sim.time > 0.5:
            break
    radial = np.hypot(sim.position[:, 0], sim.position[:, 1])
    top = float((sim.position[:, 2] + sim.radius).max())
    base = float(np.quantile(radial, 0.9))
    return math.degrees(math.atan2(top, base))


def test_heap_stands_steeper_with_rolling_resistance() -> None:
    flat, rough = _heap_angle(0.0), _heap_angle(0.3)
    assert rough > flat + 5.0, f"heap angle {flat:.1f} deg without, {rough:.1f} deg with mu_r"


def test_energy_balance_closes_with_rolling_resistance() -> None:
    """Spheres dropped into a box with rolling resistance on ball-ball and ball-wall contacts:
    the balance holds within 1 % of what was dissipated, rolling springs and plastic rotation
    included (without them it would be off by the rolling dissipation)."""
    model = LinearContactModel(
        normal_stiffness=1.0e4,
        friction=0.5,
        normal_damping_ratio=0.3,
        shear_damping_ratio=0.3,
        rolling_friction=0.2,
        rolling_damping_ratio=0.3,
    )
    worst, dissipated = drop_balance(model, 0.05 * critical_step(1.0e4))
    assert dissipated > 0.0
    assert worst < 0.01 * dissipated, f"balance off by {worst / dissipated:.2%} of dissipation"


def test_rolling_history_survives_a_checkpoint(tmp_path) -> None:
    """A run resumed from a checkpoint equals the uninterrupted one, rolling springs included."""
    _, _, _, sim = _rolling_sphere(0.2, 0.3, 0.05)
    path = sim.save_checkpoint(tmp_path / "roll.npz")
    resumed = Simulation.load_checkpoint(path)
    sim.step(3000)
    resumed.step(3000)
    np.testing.assert_array_equal(resumed.position, sim.position)
    np.testing.assert_array_equal(resumed.slot_rolling, sim.slot_rolling)
    assert np.any(sim.slot_rolling != 0.0)


def test_facet_rolling_slots_exist_only_when_a_boundary_has_rolling_resistance() -> None:
    """Without rolling resistance on any boundary the facet slots carry no rolling columns
    (memory per particle); with it on a wall they carry N_ROLLING, and the kernel fills them."""
    _, _, _, rolling = _rolling_sphere(0.2, 0.3, 0.05)
    _, _, _, plain = _rolling_sphere(0.0, 0.3, 0.05, eta_r=0.0)
    assert rolling.slot_rolling.shape[2] == N_ROLLING
    assert plain.slot_rolling.shape[2] == 0
    plain.step(100)  # the kernel runs on zero-width rolling slots
    assert np.all(np.isfinite(plain.position))


@pytest.mark.parametrize(
    "bad",
    [
        {"rolling_friction": -0.1},
        {"rolling_friction": math.nan},
        {"rolling_damping_ratio": 1.0},
        {"rolling_stiffness_factor": 0.0},
    ],
)
def test_invalid_rolling_parameters_are_refused(bad: dict) -> None:
    with pytest.raises(ConfigError, match="rolling"):
        LinearContactModel(normal_stiffness=1e4, **bad)


def test_a_checkpoint_from_before_rolling_resistance_still_loads(tmp_path) -> None:
    """Version 2 checkpoints (no rolling histories) resume, with those histories at zero."""
    import json

    _, _, _, sim = _rolling_sphere(0.0, 0.3, 0.01, eta_r=0.0)
    path = sim.save_checkpoint(tmp_path / "new.npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k not in ("rolling", "slot_rolling")}
    meta = json.loads(arrays["meta_json"].tobytes().decode())
    meta["version"] = 2
    arrays["meta_json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    old = tmp_path / "old.npz"
    np.savez(old, **arrays)
    resumed = Simulation.load_checkpoint(old)
    assert resumed.slot_rolling.shape == sim.slot_rolling.shape
    resumed.step(100)
    sim.step(100)
    np.testing.assert_array_equal(resumed.position, sim.position)
