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
