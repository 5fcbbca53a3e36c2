"""CI-sized side-by-side run of this engine and LIGGGHTS 3.8 (the peer code is the reference).

The full-size run (40,000 spheres) is bench/dem_vs_liggghts.py; its figures are in
docs/benchmarks.md. Here 3,000 spheres in an 11 cm box (the same bed height) settle for 0.6 s in
both codes from the same lattice, with the same hooke/stiffness law; then a blade half the box
wide (side gaps of 2.7 diameters, so that the bed flows round it rather than jams) is pushed
through the engine's bed in both codes. Timings are printed, not asserted.
"""

from __future__ import annotations

import shutil
from dataclasses import replace

import pytest

from dragline_sim.peers.compare import ComparisonSetup, compare

pytestmark = pytest.mark.skipif(shutil.which("liggghts") is None, reason="needs LIGGGHTS")


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    setup = replace(
        ComparisonSetup(), particles=3000, settle_steps=30_000, bench_steps=1000,
        blade_width_fraction=0.5, blade_depth_fraction=0.4,
    )  # fmt: skip
    return compare(setup, tmp_path_factory.mktemp("compare"), log=print)


def test_settled_beds_agree(figures) -> None:
    """Packing fraction within 1 % and mean coordination number within 5 % of LIGGGHTS's."""
    phi_e, phi_l = figures["packing_fraction_engine"], figures["packing_fraction_liggghts"]
    z_e, z_l = figures["coordination_engine"], figures["coordination_liggghts"]
    assert 0.5 < phi_l < 0.66, "the LIGGGHTS bed is not a settled random packing"
    assert abs(phi_e / phi_l - 1) < 0.01, (phi_e, phi_l)
    assert abs(z_e / z_l - 1) < 0.05, (z_e, z_l)


def test_blade_force_agrees(figures) -> None:
    """Time-averaged horizontal force on the blade within 15 % of LIGGGHTS's.

    The flow round the blade is chaotic, and the last bits of rounding pick which bed the blade
    meets: at this CI size the agreement depends on the machine. On an AVX2 AMD EPYC this set-up
    gave 120.2 N against 106.7 N (12.6 %), and the same set-up with 3,000 bench steps before the
    blade (so another bed) gave 111.9 N against 113.3 N (1.2 %). An earlier machine was within
    10 %. The full-size bench (40,000 spheres, docs/benchmarks.md) agrees within 1 %.
    """
    f_e, f_l = figures["blade_force_engine_N"], figures["blade_force_liggghts_N"]
    assert f_l > 1.0, "the blade met no resistance: the set-up is wrong"
    assert abs(f_e / f_l - 1) < 0.15, (f_e, f_l)
