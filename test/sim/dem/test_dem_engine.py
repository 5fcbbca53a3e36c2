"""The host loop: restart from checkpoints, blow-up detection, contact history across neighbour
list rebuilds, thread-count independence and argument checks.

References: an uninterrupted run of the same system (restart, rebuilds, threads must reproduce
it to the bit), and the documented error types.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from dragline_sim.dem.boundaries import Plane, RigidMotion, TriangleMesh, box_walls
from dragline_sim.dem.contact import H_SHEAR, LinearContactModel, new_history
from dragline_sim.dem.engine import Simulation
from dragline_sim.errors import CheckpointError, ConfigError, SimulationBlowUpError

DENSITY = 2500.0  # kg/m^3
KN = 1.0e4  # N/m
RADIUS = 0.005  # m
MASS = 4.0 / 3.0 * math.pi * RADIUS**3 * DENSITY
CRITICAL_STEP = math.sqrt(MASS / KN)
MODEL = LinearContactModel(
    normal_stiffness=KN, friction=0.5, normal_damping_ratio=0.2, shear_damping_ratio=0.2
)


pytestmark = pytest.mark.usefixtures("one_numba_thread")


def _paddle(name: str, x: float, motion: RigidMotion) -> TriangleMesh:
    """A vertical square plate in the plane x = const, 4 cm wide and tall."""
    vertices = np.array([[x, 0.0, 0.0], [x, 0.04, 0.0], [x, 0.04, 0.04], [x, 0.0, 0.04]])
    return TriangleMesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), name=name, motion=motion)


def _box_system(n_side: int = 4, layers: int = 4, **kwargs) -> Simulation:
    """Spheres on a jittered lattice in a 4 cm box, with a paddle mesh sweeping in (translating
    and turning) and a lid plane coming down, so that walls, meshes and pairs all work."""
    rng = np.random.default_rng(3)
    grid = (np.arange(n_side) + 0.5) * 0.04 / n_side
    position = np.array(
        [[x, y, 0.006 + 0.011 * k] for k in range(layers) for y in grid for x in grid]
    )
    position += rng.uniform(-5e-4, 5e-4, position.shape)
    radius = rng.uniform(0.8, 1.0, len(position)) * RADIUS
    planes = box_walls((0.0, 0.0, 0.0), (0.04, 0.04, 1.0))
    planes.append(
        Plane(
            point=(0.0, 0.0, 0.06), normal=(0.0, 0.0, -1.0), velocity=(0.0, 0.0, -0.2), name="lid"
        )
    )
    paddle = _paddle(
        "paddle",
        0.001,
        RigidMotion(
            linear_velocity=(0.05, 0.0, 0.0),
            angular_velocity=(0.0, 0.0, 0.5),
            center=(0.001, 0.02, 0.02),
        ),
    )
    return Simulation(
        position,
        radius,
        DENSITY,
        ball_model=MODEL,
        planes=planes,
        meshes=[paddle],
        velocity=rng.normal(0.0, 0.05, position.shape),
        dt=0.2 * CRITICAL_STEP,
        **kwargs,
    )


def _state(sim: Simulation) -> dict[str, np.ndarray]:
    return {
        "position": sim.position.copy(),
        "velocity": sim.velocity.copy(),
        "spin": sim.spin.copy(),
        "plane_point": sim.plane_point.copy(),
    }


def _assert_same_state(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    for name in a:
        np.testing.assert_array_equal(b[name], a[name], err_msg=name)


# --- 12: checkpoint and restart ----------------------------------------------------------------
def test_restart_from_checkpoint_reproduces_the_uninterrupted_run(tmp_path) -> None:
    reference = _box_system()
    reference.step(2000)
    assert reference.contact_count() > 0
    assert np.any(reference.slot_body[:, 0] >= len(reference.planes))  # paddle contacts exist

    first_half = _box_system()
    first_half.step(1000)
    path = first_half.save_checkpoint(tmp_path / "run" / "state.npz")
    resumed = Simulation.load_checkpoint(path)
    assert resumed.step_count == 1000
    assert resumed.time == first_half.time
    resumed.step(1000)

    _assert_same_state(_state(reference), _state(resumed))
    assert resumed.energies() == pytest.approx(reference.energies(), rel=1e-12, abs=1e-18)
    for name, (force, moment) in reference.boundary_forces().items():
        np.testing.assert_array_equal(resumed.boundary_forces()[name][0], force)
        np.testing.assert_array_equal(resumed.boundary_forces()[name][1], moment)


def test_truncated_or_corrupted_checkpoint_raises_checkpoint_error(tmp_path) -> None:
    sim = _box_system(n_side=2, layers=1)
    sim.step(10)
    good = sim.save_checkpoint(tmp_path / "good.npz").read_bytes()
    damaged = {
        "truncated.npz": good[: len(good) // 2],
        "corrupted.npz": good[: len(good) // 2] + b"\xff" * 64 + good[len(good) // 2 + 64 :],
        "garbage.npz": b"not a checkpoint" * 20,
    }
    for name, data in damaged.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(CheckpointError):
            Simulation.load_checkpoint(tmp_path / name)
    np.savez(tmp_path / "foreign.npz", position=np.zeros((3, 3)))
    with pytest.raises(CheckpointError, match="metadata"):
        Simulation.load_checkpoint(tmp_path / "foreign.npz")
    with pytest.raises(CheckpointError):
        Simulation.load_checkpoint(tmp_path / "absent.npz")


# --- 13: blow-up detection -----------------------------------------------------------------------
def _resting_and_falling(dt: float, resting_z: float) -> Simulation:
    """Three spheres high in the air and one (index 2) on the floor at height resting_z."""
    position = np.array([[0.0, 0.0, 0.5], [0.1, 0.0, 0.5], [0.2, 0.0, resting_z], [0.3, 0.0, 0.5]])
    floor = Plane(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name="floor")
    return Simulation(position, RADIUS, DENSITY, ball_model=MODEL, planes=[floor], dt=dt)


@pytest.mark.parametrize(
    ("dt", "resting_z"),
    [
        pytest.param(10.0 * CRITICAL_STEP, RADIUS * 0.999, id="dt_10x_critical"),
        pytest.param(0.2 * CRITICAL_STEP, -10.0 * RADIUS, id="huge_initial_overlap"),
    ],
)
def test_blow_up_raises_with_step_and_particle(dt: float, resting_z: float) -> None:
    sim = _resting_and_falling(dt, resting_z)
    with pytest.raises(SimulationBlowUpError, match="step") as caught:
        sim.step(200)
    error = caught.value
    assert error.particle_index == 2
    assert 1 <= error.step <= 200
    assert error.step == sim.step_count
    assert error.time_s == pytest.approx(error.step * dt)


def test_a_stable_run_does_not_raise() -> None:
    sim = _resting_and_falling(0.2 * CRITICAL_STEP, RADIUS * 0.999)
    sim.step(200)
    assert np.all(np.isfinite(sim.position))


# --- 14: contact history across rebuilds -------------------------------------------------------
def _glancing_pair(rebuild_every_step: bool, wipe_history: bool = False):
    """Spheres 1 and 2 collide obliquely (sticking, friction 2) while sphere 0 flies in and
    joins the neighbour list, shifting the pair's row in the history table.

    Returns (positions after the run (3, 3), largest shear force of the 1-2 contact (N)).
    """
    model = LinearContactModel(normal_stiffness=KN, friction=2.0)
    position = np.array([[0.0, -0.014, 0.0], [0.0, 0.0, 0.0], [0.0101, 0.0, 0.0]])
    velocity = np.array([[0.0, 1.0, 0.0], [0.0, 0.05, 0.0], [-0.1, -0.05, 0.0]])
    sim = Simulation(
        position,
        RADIUS,
        DENSITY,
        ball_model=model,
        velocity=velocity,
        gravity=(0.0, 0.0, 0.0),
        dt=0.01 * CRITICAL_STEP,
        skin=0.5 * RADIUS,
    )
    largest_shear = 0.0
    for _ in range(700):
        sim.step()
        if rebuild_every_step:
            sim._rebuild()
            if wipe_history:
                sim.history = new_history(len(sim.pair_j))
        row = np.flatnonzero(sim.pair_j[sim.row_start[1] : sim.row_start[2]] == 2)
        if row.size:
            shear = sim.history[sim.row_start[1] + row[0], H_SHEAR : H_SHEAR + 3]
            largest_shear = max(largest_shear, float(np.linalg.norm(shear)))
    return sim.position.copy(), largest_shear, sim.rebuilds


def test_pair_history_survives_neighbour_list_rebuilds() -> None:
    plain, shear, rebuilds = _glancing_pair(False)
    forced, shear_forced, forced_rebuilds = _glancing_pair(True)
    wiped, _, _ = _glancing_pair(True, wipe_history=True)
    assert forced_rebuilds > rebuilds + 600
    assert shear > 0.05 * KN * 0.0001  # a loaded shear spring (~5 % of a 1e-4 m overlap force)
    assert shear_forced == shear
    np.testing.assert_array_equal(forced, plain)
    # the check can fail: losing the history at each rebuild changes the trajectory
    assert np.max(np.abs(wiped - plain)) > 1e-7


def _slider_on_floor(rebuild_every_step: bool) -> np.ndarray:
    """A sphere sliding and then rolling across a floor mesh of 2 x 16 triangles."""
    cells = 8
    side = 0.01
    xs = np.arange(cells + 1) * side
    vertices = np.array([[x, y, 0.0] for y in (-0.01, 0.01) for x in xs])
    faces = []
    for k in range(cells):
        a, b, c, d = k, k + 1, cells + 2 + k, cells + 1 + k
        faces += [[a, b, c], [a, c, d]]
    floor = TriangleMesh(vertices, np.array(faces), name="floor")
    start = np.array([[0.005, 0.003, RADIUS - MASS * 9.81 / KN]])
    sim = Simulation(
        start,
        RADIUS,
        DENSITY,
        ball_model=MODEL,
        meshes=[floor],
        velocity=np.array([[0.6, 0.02, 0.0]]),
        dt=0.1 * CRITICAL_STEP,
    )
    for _ in range(3000):
        sim.step()
        if rebuild_every_step:
            sim._rebuild()
    assert sim.position[0, 0] > 0.04  # crossed several triangles
    return np.concatenate([sim.position[0], sim.velocity[0], sim.spin[0]])


def test_facet_history_survives_rebuilds() -> None:
    np.testing.assert_array_equal(_slider_on_floor(True), _slider_on_floor(False))


# --- 15: thread count --------------------------------------------------------------------------
@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two Numba threads")
def test_one_and_two_threads_give_identical_results() -> None:
    results = {}
    try:
        for threads in (1, 2):
            sim = _box_system(n_side=6, layers=5, threads=threads)
            sim.step(1500)
            results[threads] = (_state(sim), sim.energies())
    finally:
        numba.set_num_threads(1)
    _assert_same_state(results[1][0], results[2][0])
    for name, value in results[1][1].items():
        assert results[2][1][name] == pytest.approx(value, rel=1e-12, abs=1e-18), name


# --- 16: invalid inputs ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(effective_modulus=1e8, normal_stiffness=1e4), "not both or neither"),
        (dict(), "not both or neither"),
        (dict(normal_stiffness=1e4, friction=-0.1), "friction"),
        (dict(normal_stiffness=1e4, friction=math.nan), "friction"),
        (dict(normal_stiffness=1e4, normal_damping_ratio=1.0), "normal_damping_ratio"),
        (dict(normal_stiffness=1e4, shear_damping_ratio=1.5), "shear_damping_ratio"),
        (dict(normal_stiffness=1e4, normal_damping_ratio=-0.1), "normal_damping_ratio"),
        (dict(normal_stiffness=1e4, normal_damping_rate=-1.0), "normal_damping_rate"),
        (dict(normal_stiffness=1e4, normal_spring="linear"), "normal_spring"),
        (dict(normal_stiffness=1e4, normal_dashpot="none"), "normal_dashpot"),
        (dict(normal_stiffness=1e4, shear_dashpot="slipcut"), "shear_dashpot"),
        (dict(normal_stiffness=-1e4), "normal_stiffness"),
        (dict(normal_stiffness=1e4, shear_stiffness=-1.0), "shear_stiffness"),
        (dict(effective_modulus=math.inf), "effective_modulus"),
        (dict(effective_modulus=1e8, stiffness_ratio=0.0), "stiffness_ratio"),
    ],
)
def test_invalid_contact_model_raises_config_error(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        LinearContactModel(**kwargs)


def test_unknown_contact_key_in_config_raises() -> None:
    with pytest.raises(ConfigError, match="unknown contact keys"):
        LinearContactModel.from_config({"normal_stiffness": 1e4, "frction": 0.3})


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(position=np.zeros((2, 2))),
        dict(radius=-0.01),
        dict(position=np.array([[0.0, 0.0, math.nan]])),
        dict(dt=0.0),
        dict(local_damping=1.0),
        dict(velocity=np.array([[math.inf, 0.0, 0.0]])),
    ],
)
def test_invalid_simulation_arguments_raise_config_error(kwargs: dict) -> None:
    arguments = dict(position=np.zeros((1, 3)), radius=RADIUS, density=DENSITY)
    arguments.update(kwargs)
    with pytest.raises(ConfigError):
        Simulation(ball_model=MODEL, **arguments)
