"""Servo-controlled walls hold their target force; PFC local damping scales the unbalanced force.

References: the servo's target force (the control objective, checked through the engine's own
wall resultant and, independently, through the sum of the ball-wall spring forces computed here
from positions), and the analytic motion of a free sphere under local damping,
a = (1 - alpha) g while the force and the velocity point the same way.
"""

from __future__ import annotations

import numpy as np
import pytest

from dragline_sim.dem.boundaries import Plane, box_walls, servo_velocity
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.insertion import insert_random
from dragline_sim.errors import ConfigError

KN = 2e4
MODEL = LinearContactModel(
    normal_stiffness=KN,
    shear_stiffness=KN / 3,
    friction=0.3,
    normal_damping_ratio=0.5,
    shear_damping_ratio=0.5,
)


def test_servo_lid_holds_its_target_force() -> None:
    rng = np.random.default_rng(4)
    radius = rng.uniform(0.003, 0.004, 120)
    lo, hi = np.zeros(3), np.array([0.04, 0.04, 0.05])
    position = insert_random(radius, lo, hi, rng)
    target = 20.0  # N
    lid = Plane(
        point=hi,
        normal=(0, 0, -1),
        name="lid",
        servo_force_n=target,
        servo_gain_m_per_s_per_n=1e-2,
        servo_max_speed_m_per_s=0.5,
    )
    walls = [w for w in box_walls(lo, hi) if w.name != "max_z"] + [lid]
    sim = Simulation(
        position,
        radius,
        2500.0,
        ball_model=MODEL,
        planes=walls,
        gravity=(0, 0, 0),
        local_damping=0.3,
        threads=1,
    )
    sim.step(20_000)
    readings = []
    for _ in range(20):
        sim.step(50)
        readings.append(sim.boundary_forces()["lid"][0][2])  # balls push the lid up
    assert np.mean(readings) == pytest.approx(target, rel=0.02)
    # independent: spring forces of the balls touching the lid, from the geometry
    lid_z = sim.plane_point[-1, 2]
    overlap = sim.position[:, 2] + sim.radius - lid_z
    springs = KN * overlap[overlap > 0].sum()
    assert springs == pytest.approx(target, rel=0.05)
    assert abs(sim.plane_velocity[-1, 2]) < 0.01  # the lid has come to rest


def test_every_servo_plane_moves_as_servo_velocity_says() -> None:
    """Three servo walls with their own targets, gains and speed caps (one far from its target,
    so at its cap): after a step each wall's velocity is the scalar servo law
    :func:`servo_velocity` applied to the force the engine reports on it."""
    rng = np.random.default_rng(7)
    radius = rng.uniform(0.003, 0.004, 100)
    lo, hi = np.zeros(3), np.array([0.04, 0.04, 0.05])
    position = insert_random(radius, lo, hi, rng)
    settings = {"max_x": (5.0, 1e-3, 0.2), "max_y": (50.0, 4e-3, 0.05), "max_z": (1e4, 1e-2, 0.01)}
    walls = []
    for wall in box_walls(lo, hi, top=True):
        if wall.name in settings:
            target, gain, cap = settings[wall.name]
            wall = Plane(point=wall.point, normal=wall.normal, name=wall.name,
                         servo_force_n=target, servo_gain_m_per_s_per_n=gain,
                         servo_max_speed_m_per_s=cap)  # fmt: skip
        walls.append(wall)
    sim = Simulation(position, radius, 2500.0, ball_model=MODEL, planes=walls,
                     gravity=(0, 0, 0), local_damping=0.3, threads=1)  # fmt: skip
    sim.step(300)
    forces = sim.boundary_forces()
    capped = 0
    for k, wall in enumerate(sim.planes):
        if wall.name not in settings:
            assert np.all(sim.plane_velocity[k] == 0.0)
            continue
        target, gain, cap = settings[wall.name]
        pushed = -float(np.dot(forces[wall.name][0], sim.plane_normal[k]))
        speed = servo_velocity(pushed, target, gain, cap)
        np.testing.assert_allclose(sim.plane_velocity[k], speed * sim.plane_normal[k], atol=1e-15)
        capped += abs(speed) == cap
    assert capped >= 1  # the 10 kN lid cannot be reached: it moves in at its cap


def test_servo_settings_survive_a_checkpoint(tmp_path) -> None:
    lid = Plane(
        point=(0, 0, 0.05),
        normal=(0, 0, -1),
        name="lid",
        servo_force_n=5.0,
        servo_gain_m_per_s_per_n=1e-3,
        servo_max_speed_m_per_s=0.1,
    )
    sim = Simulation(
        np.array([[0.0, 0.0, 0.04]]),
        0.005,
        2500.0,
        ball_model=MODEL,
        planes=[lid],
        gravity=(0, 0, 0),
    )
    sim.step(10)
    sim.save_checkpoint(tmp_path / "c.npz")
    again = Simulation.load_checkpoint(tmp_path / "c.npz")
    assert again.plane_servo_force[0] == 5.0
    sim.step(100)
    again.step(100)
    np.testing.assert_array_equal(sim.plane_point, again.plane_point)


def test_servo_needs_a_gain() -> None:
    with pytest.raises(ConfigError, match="servo"):
        Plane(point=(0, 0, 0), normal=(0, 0, 1), servo_force_n=1.0)


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.7])
def test_local_damping_scales_a_free_fall(alpha: float) -> None:
    sim = Simulation(
        np.array([[0.0, 0.0, 0.0]]),
        0.01,
        2500.0,
        ball_model=MODEL,
        velocity=np.array([[0.0, 0.0, -0.1]]),
        local_damping=alpha,
        dt=1e-4,
    )
    sim.step(1000)
    expected = -0.1 - (1.0 - alpha) * 9.81 * sim.time
    assert sim.velocity[0, 2] == pytest.approx(expected, rel=1e-9)
