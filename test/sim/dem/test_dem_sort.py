"""Spatial re-ordering of particles (``Simulation(spatial_sort_every=k)``).

Checked against the unsorted engine (the same run with rows left in input order: positions
equal to rounding after hundreds of steps with rebuilds, walls and a moving mesh), against
the pair list's own definition (every pair and its history found again after relabelling,
vectors on body 1 turned when the bodies swap), and against itself across a checkpoint
(bitwise).
"""

from __future__ import annotations

import numpy as np
import pytest

from dragline_sim.dem import neighbours
from dragline_sim.dem.boundaries import RigidMotion, TriangleMesh, box_walls
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.dem.engine import Simulation
from dragline_sim.dem.history import CONTACT_HISTORY
from dragline_sim.dem.insertion import lattice_positions
from dragline_sim.errors import ConfigError

pytestmark = pytest.mark.usefixtures("one_numba_thread")

RADIUS = 0.005
HI = (0.08, 0.08, 0.1)
MODEL = LinearContactModel(
    effective_modulus=2e7, stiffness_ratio=1.5, friction=0.5,
    normal_damping_ratio=0.2, shear_damping_ratio=0.1,
    rolling_friction=0.1,
)  # fmt: skip


def _shuffled_bed(seed: int = 1):
    rng = np.random.default_rng(seed)
    position = lattice_positions(RADIUS, np.zeros(3), np.array(HI), "hcp")
    position = position[position[:, 2] < 0.05]
    order = rng.permutation(len(position))
    radius = RADIUS * (1.003 + 0.003 * rng.uniform(-1, 1, len(position)))
    velocity = 0.2 * rng.standard_normal(position.shape)
    return position[order], radius[order], velocity[order]


def _simulation(sort_every: int) -> Simulation:
    position, radius, velocity = _shuffled_bed()
    blade = TriangleMesh(
        np.array([[0.01, 0.0, 0.0], [0.01, 0.08, 0.0], [0.01, 0.08, 0.04], [0.01, 0.0, 0.04]]),
        np.array([[0, 1, 2], [0, 2, 3]]),
        name="blade",
        motion=RigidMotion(linear_velocity=(0.5, 0.0, 0.0)),
    )
    return Simulation(
        position, radius, 2500.0, ball_model=MODEL, velocity=velocity,
        planes=box_walls((0, 0, 0), HI), meshes=[blade], spatial_sort_every=sort_every,
    )  # fmt: skip


def test_a_sorted_run_equals_the_unsorted_run_to_rounding() -> None:
    plain, ordered = _simulation(0), _simulation(1)
    assert not np.array_equal(ordered.particle_id, plain.particle_id)  # rows moved at once
    for _ in range(4):
        plain.step(100)
        ordered.step(100)
        back = np.argsort(ordered.particle_id)
        np.testing.assert_allclose(ordered.position[back], plain.position, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ordered.spin[back], plain.spin, rtol=1e-9, atol=1e-9)
    assert ordered.rebuilds == plain.rebuilds > 3  # sorted at several rebuilds
    forces_plain, forces_ordered = plain.boundary_forces(), ordered.boundary_forces()
    for name, (force, _) in forces_plain.items():
        np.testing.assert_allclose(forces_ordered[name][0], force, rtol=1e-9, atol=1e-9)
    energy_plain, energy_ordered = plain.energies(), ordered.energies()
    for name, value in energy_plain.items():
        assert energy_ordered[name] == pytest.approx(value, rel=1e-9, abs=1e-15), name


def test_sorting_puts_neighbours_near_each_other_in_memory() -> None:
    plain, ordered = _simulation(0), _simulation(1)

    def spread(sim):
        first = np.repeat(np.arange(len(sim.radius)), np.diff(sim.row_start))
        return float(np.median(np.abs(sim.pair_j - first)))

    assert spread(ordered) < 0.2 * spread(plain)  # here 12 against 111 (a third of N)


def test_relabelled_pairs_keep_their_history_and_turn_vectors_on_body_1() -> None:
    rng = np.random.default_rng(3)
    position, radius, _ = _shuffled_bed()
    row_start, pair_j, _, _ = neighbours.build_pair_list(position, radius, 0.002)
    history = rng.standard_normal((len(pair_j), CONTACT_HISTORY.width))
    new_of_old = rng.permutation(len(radius))
    new_start, new_j, (moved,) = neighbours.relabel_pairs(
        row_start, pair_j, (history,), (CONTACT_HISTORY.swap_sign,), new_of_old
    )
    found = {}
    for a in range(len(radius)):
        row = new_j[new_start[a] : new_start[a + 1]]
        assert np.all(np.diff(row) > 0) and np.all(row > a)  # sorted, half list
        for s in range(new_start[a], new_start[a + 1]):
            found[(a, int(new_j[s]))] = moved[s]
    assert len(found) == len(pair_j)
    vector = CONTACT_HISTORY.swap_sign < 0
    for i in range(len(radius)):
        for p in range(row_start[i], row_start[i + 1]):
            a, b = new_of_old[i], new_of_old[pair_j[p]]
            row = found[(min(a, b), max(a, b))]
            expected = history[p].copy()
            if a > b:
                expected[vector] *= -1.0
            np.testing.assert_array_equal(row, expected)
    assert vector.sum() == 6  # shear and dashpot force vectors; overlap, F_n^l are scalars


def test_a_sorted_run_resumes_bitwise(tmp_path) -> None:
    whole, half = _simulation(2), _simulation(2)
    whole.step(300)
    half.step(150)
    path = half.save_checkpoint(tmp_path / "half.npz")
    resumed = Simulation.load_checkpoint(path)
    resumed.step(150)
    assert resumed.spatial_sort_every == 2
    for name in ("position", "velocity", "spin", "particle_id", "history", "slot_history"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(whole, name))


@pytest.mark.parametrize("bad", [-1, 1.5])
def test_a_bad_sort_interval_is_refused(bad) -> None:
    position, radius, _ = _shuffled_bed()
    with pytest.raises(ConfigError, match="spatial_sort_every"):
        Simulation(position, radius, 2500.0, ball_model=MODEL, spatial_sort_every=bad)
