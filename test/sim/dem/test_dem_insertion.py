"""Random insertion and lattices, checked with scipy's cKDTree (an independent neighbour search)."""

import math
import time

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dragline_sim.dem.insertion import RSA_JAMMING_FRACTION, insert_random, lattice_positions
from dragline_sim.dem.size_distribution import RosinRammler
from dragline_sim.errors import ConfigError

BOX_LO = np.array([-0.5, 0.0, 1.0])
BOX_HI = np.array([0.5, 2.0, 2.5])


def _min_gap(position: np.ndarray, radius: np.ndarray) -> float:
    """Smallest surface gap (m) over all sphere pairs closer than two largest diameters."""
    pairs = cKDTree(position).query_pairs(4.0 * radius.max(), output_type="ndarray")
    if len(pairs) == 0:
        return math.inf
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(position[i] - position[j], axis=1) - radius[i] - radius[j]
    return float(gap.min())


def _inside(position: np.ndarray, radius: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    r = radius[:, None]
    return bool(np.all(position - r >= lo) and np.all(position + r <= hi))


def test_monodisperse_insertion_has_no_overlaps_and_stays_in_box() -> None:
    radius = np.full(3000, 0.02)
    position = insert_random(radius, BOX_LO, BOX_HI, np.random.default_rng(0))
    assert position.shape == (3000, 3)
    assert _min_gap(position, radius) >= 0.0
    assert _inside(position, radius, BOX_LO, BOX_HI)


def test_polydisperse_insertion_keeps_input_order() -> None:
    rng = np.random.default_rng(1)
    radius = RosinRammler(0.04, 1.5, 0.01, 0.08).sample(4000, rng)
    position = insert_random(radius, BOX_LO, BOX_HI, rng)
    # Each centre belongs to the radius at the same index: the per-sphere checks hold.
    assert _min_gap(position, radius) >= 0.0
    assert _inside(position, radius, BOX_LO, BOX_HI)


def test_insertion_spreads_uniformly() -> None:
    radius = np.full(5000, 0.01)
    position = insert_random(radius, BOX_LO, BOX_HI, np.random.default_rng(2))
    # Dilute: the mean of each coordinate is near the box centre (SE ~ L/sqrt(12 N)).
    centre = 0.5 * (BOX_LO + BOX_HI)
    se = (BOX_HI - BOX_LO) / math.sqrt(12 * 5000)
    assert np.all(np.abs(position.mean(axis=0) - centre) < 5 * se)


def test_insertion_is_deterministic_for_a_seed() -> None:
    radius = np.full(500, 0.03)
    a = insert_random(radius, BOX_LO, BOX_HI, np.random.default_rng(3))
    b = insert_random(radius, BOX_LO, BOX_HI, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)


def test_hundred_thousand_spheres_in_seconds() -> None:
    rng = np.random.default_rng(4)
    insert_random(np.full(10, 0.01), np.zeros(3), np.ones(3), rng)  # compile outside the timing
    radius = rng.uniform(0.004, 0.006, 100_000)
    start = time.perf_counter()
    position = insert_random(radius, np.zeros(3), np.ones(3), rng)
    elapsed = time.perf_counter() - start
    assert elapsed < 10.0
    assert _min_gap(position, radius) >= 0.0


def test_jam_raises_with_count_and_solid_fraction() -> None:
    radius = np.full(2000, 0.05)  # solid fraction 1.05 in a unit box: cannot fit
    with pytest.raises(ConfigError, match=r"placed \d+ of 2000 .*requested 1\.047.*taller") as info:
        insert_random(
            radius, np.zeros(3), np.ones(3), np.random.default_rng(5), max_attempts_per_particle=200
        )
    assert str(RSA_JAMMING_FRACTION) in str(info.value)


def test_sphere_wider_than_box_is_rejected() -> None:
    with pytest.raises(ConfigError, match="does not fit"):
        insert_random(np.array([0.6]), np.zeros(3), np.ones(3), np.random.default_rng(6))


@pytest.mark.parametrize(
    "radius", [np.array([0.01, -0.01]), np.array([0.01, np.nan]), np.zeros((2, 2))]
)
def test_bad_radii_are_rejected(radius: np.ndarray) -> None:
    with pytest.raises(ConfigError):
        insert_random(radius, np.zeros(3), np.ones(3), np.random.default_rng(7))


def test_bad_box_is_rejected() -> None:
    with pytest.raises(ConfigError, match="box"):
        insert_random(np.array([0.01]), np.ones(3), np.zeros(3), np.random.default_rng(8))


def test_no_spheres_gives_empty_positions() -> None:
    assert insert_random(np.zeros(0), np.zeros(3), np.ones(3), np.random.default_rng(9)).shape == (
        0,
        3,
    )


# ----------------------------------------------------------------------------- lattices


def test_cubic_lattice_by_hand() -> None:
    position = lattice_positions(0.5, np.zeros(3), np.array([3.0, 2.0, 1.0]))
    assert position.shape == (6, 3)  # 3 x 2 x 1 unit cells
    np.testing.assert_allclose(position[0], [0.5, 0.5, 0.5])
    np.testing.assert_allclose(position[-1], [2.5, 1.5, 0.5])


HCP_PERIOD = (1.0, math.sqrt(3.0), 2.0 * math.sqrt(2.0 / 3.0))  # in units of the spacing


@pytest.mark.parametrize(
    ("lattice", "period", "expected_fraction"),
    [("cubic", (1.0, 1.0, 1.0), math.pi / 6), ("hcp", HCP_PERIOD, math.pi / math.sqrt(18))],
)
def test_lattice_touching_spheres_and_density(
    lattice: str, period: tuple, expected_fraction: float
) -> None:
    r = 0.05
    lo, hi = np.zeros(3), np.array([2.0, 2.0, 2.0])
    position = lattice_positions(r, lo, hi, lattice=lattice)
    radius = np.full(len(position), r)
    assert _inside(position, radius, lo, hi)
    assert _min_gap(position, radius) == pytest.approx(0.0, abs=1e-12)
    # A half-open interior window of whole lattice periods holds an exact number of centres.
    start = np.array([0.5, 0.5, 0.5]) + 1e-7
    window = 2 * r * np.array(period) * 5
    inner = np.all((position >= start) & (position < start + window), axis=1)
    fraction = inner.sum() * 4 / 3 * math.pi * r**3 / np.prod(window)
    assert fraction == pytest.approx(expected_fraction, rel=1e-9)
    # Interior spheres touch 6 (cubic) or 12 (hcp) neighbours.
    tree = cKDTree(position)
    contacts = tree.query_ball_point(position[inner], 2 * r * (1 + 1e-9), return_length=True) - 1
    assert set(contacts.tolist()) == {6 if lattice == "cubic" else 12}


def test_lattice_gap_and_count() -> None:
    position = lattice_positions(
        0.01, np.zeros(3), np.ones(3), lattice="hcp", gap_m=0.002, count=100
    )
    assert position.shape == (100, 3)
    assert _min_gap(position, np.full(100, 0.01)) == pytest.approx(0.002)
    assert np.all(np.diff(position[:, 2]) >= 0.0)  # lowest layers first
    with pytest.raises(ConfigError, match="only"):
        lattice_positions(0.2, np.zeros(3), np.ones(3), count=100)
    with pytest.raises(ConfigError, match="valid lattices"):
        lattice_positions(0.01, np.zeros(3), np.ones(3), lattice="fcc")
