"""CI-sized virtual triaxial tests (300 spheres) on the DEM engine, through the sweep runner.

References: the control objective (lateral stress p_c within 2 % while the specimen deforms);
equilibrium of the specimen as a whole (with negligible inertia both platens carry the same
force); the physical bounds of a granular specimen's Poisson's ratio in compression (0 < nu <
0.5 before dilation dominates); the quasi-static inertial-number limit 1e-3 (GDR MiDi 2004);
and monotonic trends of granular physics (more contact friction gives a stronger specimen,
stiffer contacts a stiffer one).
"""

from __future__ import annotations

import json
from pathlib import Path

import numba
import numpy as np
import pytest

from dragline_sim.sweep import Task, run_sweep
from dragline_sim.triaxial import (
    QuasiStaticError,
    TriaxialSettings,
    consolidate,
    make_specimen,
    run_triaxial_point,
    run_triaxial_test,
)

# CI size: 300 spheres, contacts 1,000 times stiffer than p_c, inertial number 5e-4. Up to 8 %
# axial strain: with 5 %, one machine's rounding put one test's peak at 4.9 % strain, too late to
# see the drop after it (the test stops once past the peak, so the bound only matters then).
CI = {"particle_count": 300, "inertial_number": 5e-4, "max_axial_strain": 0.08}
E_STAR = 1e9  # Pa
FRICTION = 0.5


@pytest.fixture(scope="module", autouse=True)
def one_numba_thread():
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(previous)


@pytest.fixture(scope="module")
def base_point(tmp_path_factory) -> dict:
    """E* = 1 GPa, mu = 0.5 at 1 and 2 MPa, run as a one-task sweep (in this process)."""
    folder = tmp_path_factory.mktemp("triaxial")
    params = {
        "effective_modulus_pa": E_STAR,
        "friction": FRICTION,
        "stiffness_ratio": 1.0,
        "pressures_pa": [1e6, 2e6],
        "seed": 0,
        "plot_path": str(folder / "curves.png"),
        "include_curves": True,
        **CI,
    }
    records = run_sweep(
        run_triaxial_point,
        [Task("base", params)],
        folder / "results.jsonl",
        workers=1,
        progress=False,
    )
    assert len(records) == 1, "the triaxial task failed; see results.jsonl"
    return records[0]["result"]


def test_ci_triaxial_curve_has_a_peak_and_holds_the_confinement(base_point: dict) -> None:
    for test in base_point["tests"]:
        curves = test["curves"]
        deviator = np.asarray(curves["deviatoric_stress_pa"])
        strain = np.asarray(curves["axial_strain"])
        p_c = test["pressure_pa"]
        # a peak inside the test, then a lower deviator at the end
        assert test["peak_before_end"]
        assert test["peak_axial_strain"] < strain[-1] - 0.005
        assert test["final_deviatoric_stress_pa"] < 0.97 * test["peak_deviatoric_stress_pa"]
        assert test["peak_deviatoric_stress_pa"] > 0.5 * p_c
        # the confining stress held within 2 % at every record, each lateral axis
        lateral = np.asarray(curves["lateral_stress_pa"])
        assert np.max(np.abs(lateral / p_c - 1)) < 0.02
        assert test["lateral_stress_error_each_axis_max"] < 0.02
        # equilibrium: the two platens carry the same stress (mean difference below 2 %)
        walls = np.asarray(curves["wall_stress_pa"])
        loaded = deviator > 0.2 * test["peak_deviatoric_stress_pa"]
        difference = np.abs(walls[loaded, 4] - walls[loaded, 5]) / walls[loaded, 4:].mean(axis=1)
        assert difference.mean() < 0.02
        # a granular specimen in compression: 0 < nu < 0.5; quasi-static
        assert 0.0 < test["poisson_ratio"] < 0.5
        assert test["inertial_number_max"] < 1e-3
        assert 0.3 < test["consolidated_porosity"] < 0.5


def test_ci_point_summary_is_json_with_mohr_coulomb_and_plot(base_point: dict) -> None:
    text = json.dumps(base_point, allow_nan=False)
    assert json.loads(text)["settings"]["particle_count"] == 300
    envelope = base_point["mohr_coulomb"]
    assert 10.0 < envelope["friction_angle_deg"] < 40.0
    mean = base_point["mean"]
    assert mean["thesis_poisson_ratio"] == pytest.approx(-mean["poisson_ratio"])
    assert 0.2 < mean["friction_coefficient"] < 0.7
    assert base_point["quasi_static"]
    assert Path(base_point["plot"]).stat().st_size > 10_000


def test_more_friction_gives_a_higher_friction_coefficient(base_point: dict) -> None:
    low = run_triaxial_point(E_STAR, 0.1, 1.0, pressures_pa=(1e6,), seed=0, **CI)
    base = base_point["tests"][0]
    assert low["tests"][0]["friction_coefficient"] < base["friction_coefficient"] - 0.05


def test_rolling_resistance_gives_a_higher_friction_coefficient(base_point: dict) -> None:
    """Spheres' mu_f saturates with the contact friction; rolling resistance lifts it (Ai et
    al. 2011; measured at full size by bench/triaxial_rolling.py: 0.46 -> 0.76 at mu_r 0.5)."""
    rolling = run_triaxial_point(
        E_STAR, FRICTION, 1.0, pressures_pa=(1e6,), seed=0, rolling_friction=0.5,
        rolling_damping_ratio=0.3, **CI,
    )  # fmt: skip
    base = base_point["tests"][0]
    assert rolling["settings"]["rolling_friction"] == 0.5
    assert rolling["tests"][0]["friction_coefficient"] > base["friction_coefficient"] + 0.1


def test_stiffer_contacts_give_a_higher_youngs_modulus(base_point: dict) -> None:
    soft = run_triaxial_point(E_STAR / 3, FRICTION, 1.0, pressures_pa=(1e6,), seed=0, **CI)
    base = base_point["tests"][0]
    assert soft["tests"][0]["youngs_modulus_pa"] < 0.7 * base["youngs_modulus_pa"]


def test_consolidation_reaches_an_isotropic_pressure() -> None:
    settings = TriaxialSettings(**CI)
    specimen = make_specimen(settings, E_STAR, 1.0, seed=1)
    consolidated = consolidate(specimen, E_STAR, 1.0, 2e6, settings)
    np.testing.assert_allclose(
        consolidated.wall_stress_pa, 2e6, rtol=settings.consolidation_tolerance
    )
    assert consolidated.porosity > specimen.porosity - 0.05


def test_a_dynamic_strain_rate_is_refused_before_any_step() -> None:
    settings = TriaxialSettings(**{**CI, "strain_rate_per_s": 1e3})
    specimen = make_specimen(TriaxialSettings(**CI), E_STAR, 1.0, seed=1)
    with pytest.raises(QuasiStaticError, match="inertial number"):
        run_triaxial_test(specimen, E_STAR, FRICTION, 1.0, 1e6, settings)
