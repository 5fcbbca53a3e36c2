"""Packing measures against independent references: cap volumes, lattices, direct integration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from dragline_sim.dem.analysis import (
    bed_height,
    contact_counts,
    contact_pairs,
    coordination_number,
    packing_fraction,
    sphere_box_volume,
)

BIG = 10.0  # a face this far away does not cut a unit sphere


def lattice(kind: str, cells: int, radius: float = 1.0) -> tuple[np.ndarray, float]:
    """Touching spheres on a cubic lattice of ``cells``^3 unit cells; (centres, cell side)."""
    basis = {
        "sc": [[0, 0, 0]],
        "bcc": [[0, 0, 0], [0.5, 0.5, 0.5]],
        "fcc": [[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]],
    }[kind]
    nearest = {"sc": 1.0, "bcc": math.sqrt(3) / 2, "fcc": 1 / math.sqrt(2)}[kind]
    side = 2 * radius / nearest  # nearest neighbours touch
    corners = np.array(np.meshgrid(*[np.arange(cells)] * 3, indexing="ij")).reshape(3, -1).T
    points = (corners[:, None, :] + np.array(basis)[None]).reshape(-1, 3)
    return points * side, side


def cap_volume(radius: float, height: float) -> float:
    return math.pi * height**2 * (3 * radius - height) / 3


@pytest.mark.parametrize("cut", [-0.9, -0.3, 0.0, 0.45, 0.99])
def test_sphere_cut_by_one_face_is_a_cap(cut: float) -> None:
    # z >= cut keeps a cap of height 1 - cut of the unit sphere.
    volume = sphere_box_volume([[0, 0, 0]], [1.0], [-BIG, -BIG, cut], [BIG, BIG, BIG])
    assert volume[0] == pytest.approx(cap_volume(1.0, 1.0 - cut), rel=1e-10)
    # The same cap cut from the side, through an x face.
    volume = sphere_box_volume([[0, 0, 0]], [1.0], [-BIG, -BIG, -BIG], [-cut, BIG, BIG])
    assert volume[0] == pytest.approx(cap_volume(1.0, 1.0 - cut), rel=1e-10)


def test_octant_and_quarter_by_symmetry() -> None:
    sphere = 4 / 3 * math.pi
    centre = [[3.0, -2.0, 1.0]]
    octant = sphere_box_volume(centre, [1.0], [3, -2, 1], [BIG, BIG, BIG])
    quarter = sphere_box_volume(centre, [1.0], [3, -2, -BIG], [BIG, BIG, BIG])
    assert octant[0] == pytest.approx(sphere / 8, rel=1e-10)
    assert quarter[0] == pytest.approx(sphere / 4, rel=1e-10)


def test_sphere_cut_by_five_faces_matches_direct_integration() -> None:
    lo, hi = np.array([-0.3, 0.2, -0.8]), np.array([0.5, 1.5, 0.4])

    def chord(x: float, z: float) -> float:  # length of the y-chord inside the box
        h = math.sqrt(max(1 - x * x - z * z, 0.0))
        return max(0.0, min(hi[1], h) - max(lo[1], -h))

    def slice_area(z: float) -> float:
        s = math.sqrt(max(1 - z * z, 0.0))
        a, b = max(lo[0], -s), min(hi[0], s)
        return integrate.quad(chord, a, b, args=(z,), epsabs=1e-13)[0] if b > a else 0.0

    reference = integrate.quad(slice_area, lo[2], hi[2], epsabs=1e-13, limit=200)[0]
    assert sphere_box_volume([[0, 0, 0]], [1.0], lo, hi)[0] == pytest.approx(reference, rel=1e-8)


def test_spheres_inside_and_outside_count_whole_or_nothing() -> None:
    volume = sphere_box_volume(
        [[0, 0, 0], [5, 5, 5], [0.5, 0.5, 0.5]], [0.2, 0.2, 0.5], [-1] * 3, [1] * 3
    )
    np.testing.assert_allclose(volume, [4 / 3 * math.pi * 0.008, 0.0, 4 / 3 * math.pi * 0.125])


@pytest.mark.parametrize(
    ("kind", "expected"),
    [
        ("sc", math.pi / 6),
        ("bcc", math.pi * math.sqrt(3) / 8),
        ("fcc", math.pi / (3 * math.sqrt(2))),
    ],
)
def test_lattice_packing_fraction_over_whole_cells_at_any_offset(
    kind: str, expected: float
) -> None:
    radius = 0.005
    points, side = lattice(kind, 8, radius)
    for offset in ([2.3, 2.71, 3.05], [2.0, 2.0, 2.0], [2.5, 3.9, 2.2]):
        lo = np.array(offset) * side
        assert packing_fraction(points, radius, lo, lo + 3 * side) == pytest.approx(
            expected, rel=1e-9
        )


def test_packing_fraction_of_partial_cells_stays_within_a_percent() -> None:
    points, side = lattice("fcc", 10)
    lo = np.array([2.17, 2.4, 2.9]) * side
    phi = packing_fraction(points, 1.0, lo, lo + np.array([4.3, 3.7, 5.1]) * side)
    assert phi == pytest.approx(math.pi / (3 * math.sqrt(2)), rel=0.01)


@pytest.mark.parametrize(("kind", "neighbours"), [("sc", 6), ("bcc", 8), ("fcc", 12)])
def test_lattice_coordination_in_core_region(kind: str, neighbours: int) -> None:
    points, side = lattice(kind, 6, radius=0.005)
    core = (np.full(3, 1.9 * side), np.full(3, 4.1 * side))
    assert coordination_number(points, 0.005, region=core) == pytest.approx(neighbours)
    # Whole lattice: surface spheres have fewer contacts.
    assert coordination_number(points, 0.005) < neighbours


def test_contact_pairs_of_a_simple_cubic_block() -> None:
    points, _ = lattice("sc", 4)
    pairs = contact_pairs(points, 1.0)
    assert len(pairs) == 3 * 4 * 4 * 3  # 3 axes x 16 lines x 3 bonds
    assert np.all(pairs[:, 0] < pairs[:, 1])
    gaps = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
    np.testing.assert_allclose(gaps, 2.0)


def test_tolerance_separates_near_misses() -> None:
    points = np.array([[0, 0, 0], [2.0 + 1e-6, 0, 0]])
    assert len(contact_pairs(points, 1.0)) == 0
    assert len(contact_pairs(points, 1.0, tolerance=1e-6)) == 1


def test_rattlers_are_removed_repeatedly() -> None:
    points, side = lattice("fcc", 3)
    # A chain of two hanging off the lattice: the end has 1 contact; once it goes, so does the
    # other.
    tip = points[np.argmax(points[:, 0])] + np.array([2.0, 0, 0])
    chain = np.vstack([points, tip, tip + [2.0, 0, 0]])
    counts = contact_counts(chain, 1.0, exclude_rattlers=True, min_contacts=2)
    assert np.all(counts[-2:] == -1) and np.all(counts[:-2] >= 3)  # lattice corners keep 3
    np.testing.assert_array_equal(contact_counts(points, 1.0), counts[:-2] - (counts[:-2] < 0))
    with_rattlers = coordination_number(chain, 1.0)
    without = coordination_number(chain, 1.0, exclude_rattlers=True, min_contacts=2)
    assert without == pytest.approx(coordination_number(points, 1.0))
    assert without > with_rattlers


def test_bed_height_is_a_quantile_of_particle_tops() -> None:
    points = np.column_stack([np.zeros(100), np.zeros(100), np.linspace(0.0, 0.99, 100)])
    assert bed_height(points, 0.01, quantile=1.0) == pytest.approx(1.0)
    assert bed_height(points, 0.01, quantile=0.5) == pytest.approx(0.505)


def test_bad_shapes_are_rejected() -> None:
    with pytest.raises(ValueError, match="shape"):
        packing_fraction(np.zeros((3, 2)), 1.0, [0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match="lo < hi"):
        packing_fraction(np.zeros((3, 3)), 1.0, [0, 0, 0], [1, 0, 1])
    with pytest.raises(ValueError, match="positive"):
        contact_pairs(np.zeros((2, 3)), [1.0, -1.0])
