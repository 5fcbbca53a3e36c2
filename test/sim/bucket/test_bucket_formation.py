"""The formation bed: bulk-density calibration (thesis 3.3.5: within 2 % in at most 5
measurements) and one gravity deposit shared by every density of a formation.
Reference: the density measured independently over the bed's core (exact sphere-box volumes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dragline_sim.bucket.formation import region_density
from dragline_sim.bucket.run import packing_path, prepare_bed
from dragline_sim.bucket.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "bucket" / "reduced.toml"


def _micro(density: float):
    return load_scenario(SCENARIO).with_changes(
        formation={
            "size": {"kind": "uniform", "r_min_m": 0.055, "r_max_m": 0.07},
            "bulk_density_kg_per_m3": density,
        },
        bin={"length_in_bucket_lengths": 4.0, "depth_in_bucket_heights": 1.0},
    )


def test_two_densities_share_one_deposit_and_both_calibrate(tmp_path) -> None:
    beds = {}
    for density in (1500.0, 2000.0):
        scenario = _micro(density)
        beds[density] = prepare_bed(scenario, tmp_path / f"run_{density:.0f}", log=lambda m: None)
    packings = list((tmp_path / "packings").iterdir())
    assert len(packings) == 1 and packings[0] == packing_path(_micro(1500.0), tmp_path / "packings")
    for density, bed in beds.items():
        assert len(bed.calibration) <= 5
        assert bed.calibration[-1].bulk_density_kg_per_m3 == pytest.approx(density, rel=0.02)
        # independent check: the bulk density over the bed's core, away from walls and surface
        margin = 2 * bed.radius.max()
        lo = bed.bin_lo + margin
        hi = np.array([bed.bin_hi[0] - margin, bed.bin_hi[1] - margin, bed.surface_z_m - margin])
        core = region_density(bed.position, bed.radius, bed.mass, (lo, hi))
        assert core == pytest.approx(density, rel=0.08)
    assert len(beds[1500.0].radius) == len(beds[2000.0].radius)
    ratio = beds[2000.0].particle_density_kg_per_m3 / beds[1500.0].particle_density_kg_per_m3
    assert ratio == pytest.approx(2000 / 1500, rel=0.05)


def test_surface_level_is_the_mass_equivalent_height_whatever_the_particle_size() -> None:
    """References: a simple cubic lattice of n layers of spheres 2r across fills exactly
    n 2r (to the slab's sampling of the layering, 3 %); spheres inserted at random below
    a lid at H have their half-fraction point at H - r (to within r: random insertion packs
    a little denser against a wall). The envelope of the particle tops would read H for
    both, whatever r: the level must not."""
    from dragline_sim.bucket.formation import surface_height
    from dragline_sim.dem.insertion import insert_random

    r, layers = 0.1, 5
    grid = np.array([(i, j, k) for i in range(20) for j in range(20) for k in range(layers)])
    lattice = grid * 2.0 * r + r
    level = surface_height(lattice, np.full(len(lattice), r), [0, 0, 0], [4, 4, 10], 0.4)
    assert level == pytest.approx(layers * 2.0 * r, rel=0.03)
    for radius in (0.05, 0.03):
        count = int(0.2 * 16.0 / (4.0 / 3.0 * np.pi * radius**3))
        position = insert_random(
            np.full(count, radius), [0, 0, 0], [4, 4, 1.0], np.random.default_rng(1)
        )
        level = surface_height(position, np.full(count, radius), [0, 0, 0], [4, 4, 1.0], 0.1)
        assert abs(level - (1.0 - radius)) < radius


def test_a_few_spheres_large_against_the_bin_still_deposit() -> None:
    """Table 3.9's coarsest range (radius 0.95-1.0 m) in a bin 2.7 m deep: random insertion
    at the usual 0.25 column jams; the deposit rains them from a looser column instead."""
    from dragline_sim.bucket.formation import FormationSpec, deposit

    spec = FormationSpec(
        bulk_density_kg_per_m3=1900.0,
        size={"kind": "uniform", "r_min_m": 0.95, "r_max_m": 1.0},
        stiffness_scale=0.01,
    )
    packing = deposit(spec, [0.0, -4.0, 0.0], [28.6, 4.0, 2.7], seed=0, threads=1)
    assert len(packing.radius) > 50
    assert np.all(packing.position[:, 2] - packing.radius > -0.05)  # on the floor, not through it
