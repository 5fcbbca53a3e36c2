"""Staged generation of the calibration dataset (thesis 3.2.3) on this engine's triaxial lab.

References: the stage-one cube of the thesis (E* 0.1-100 GPa, mu 0.36-57.3, k* 1-5); the
earth-material ranges it prunes by; a Latin hypercube puts one sample in each of n equal slices
of every axis; and the sweep's own record of what ran.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dragline_sim.calibration import generate
from dragline_sim.calibration.cli import main as calibrate_main
from dragline_sim.calibration.dataset import read_dataset_csv
from dragline_sim.errors import ConfigError


def test_stage_one_samples_the_thesis_cube_one_per_slice() -> None:
    tasks = generate.stage_tasks(1, 20, generate.Box(generate.STAGE_ONE))
    e = np.array([t.params["effective_modulus_pa"] for t in tasks])
    mu = np.array([t.params["friction"] for t in tasks])
    k = np.array([t.params["stiffness_ratio"] for t in tasks])
    mu_r = np.array([t.params["rolling_friction"] for t in tasks])
    assert e.min() >= 1e8 and e.max() <= 1e11 and mu.min() >= 0.36 and mu.max() <= 57.3
    assert k.min() >= 1.0 and k.max() <= 5.0
    assert mu_r.min() >= 0.0 and mu_r.max() <= 2.0  # beyond the thesis: rolling resistance
    assert sorted(np.floor(mu_r / 2.0 * 20).astype(int)) == list(range(20))
    slices = np.floor((np.log(e) - math.log(1e8)) / (math.log(1e11) - math.log(1e8)) * 20)
    assert sorted(slices.astype(int)) == list(range(20))  # Latin hypercube, log scale
    assert [t.key for t in generate.stage_tasks(1, 20, generate.Box(generate.STAGE_ONE))] == [
        t.key for t in tasks
    ]  # the same arguments give the same tasks: a rerun resumes


def test_refined_box_spans_the_earth_material_points_only() -> None:
    good = {"youngs_modulus_pa": 1e9, "resilient_modulus_pa": 8e8, "poisson_ratio": 0.3,
            "friction_coefficient": 0.5}  # fmt: skip
    bad = dict(good, poisson_ratio=0.7)
    records = [
        {"params": {"effective_modulus_pa": 1e9, "friction": 0.5, "stiffness_ratio": 1.0},
         "result": {"tests": [good]}},
        {"params": {"effective_modulus_pa": 1e10, "friction": 2.0, "stiffness_ratio": 2.0},
         "result": {"tests": [good, good]}},
        {"params": {"effective_modulus_pa": 1e11, "friction": 50.0, "stiffness_ratio": 5.0},
         "result": {"tests": [bad]}},
    ]  # fmt: skip
    box = generate.refined_box(records)
    low, high, _ = box.ranges["effective_modulus_pa"]
    assert 5e8 < low < 1e9 and 1e10 < high < 2e10
    assert box.ranges["friction"][1] < 3.0
    assert box.ranges["stiffness_ratio"][0] >= generate.LATER_STAGE_MIN_STIFFNESS_RATIO
    low, high, _ = box.ranges["rolling_friction"]  # points sampled without it: mu_r = 0
    assert low == 0.0 and high < 0.01
    with pytest.raises(ConfigError, match="earth-material"):
        generate.refined_box(records[2:])


def test_generated_points_give_a_training_csv_and_resume(tmp_path) -> None:
    """Two CI-sized points (300 spheres, a soft corner of the cube) through the sweep, then the
    dataset command: one row per test, provenance beside it; a rerun runs nothing."""
    from dragline_sim.sweep import run_sweep

    box = generate.Box({"effective_modulus_pa": (5e8, 1e9, "log"), "friction": (0.4, 1.0, "log"),
                        "stiffness_ratio": (1.0, 1.5, "linear"),
                        "rolling_friction": (0.2, 0.5, "linear")})  # fmt: skip
    tasks = generate.stage_tasks(
        1, 2, box, particle_count=300, inertial_number=5e-4, max_axial_strain=0.05
    )
    results = tmp_path / "triaxial.jsonl"
    records = run_sweep(generate.run_calibration_point, tasks, results, workers=1, progress=False)
    assert all(r["result"] for r in records)
    out = tmp_path / "dataset.csv"
    assert calibrate_main(["dataset", "--results", str(results), "--out", str(out)]) == 0
    dataset = read_dataset_csv(out)
    provenance = (tmp_path / "dataset.json").read_text()
    assert '"points": 2' in provenance and "code_version" in provenance
    from dragline_sim.calibration.calibrator import code_version

    assert json.loads(provenance)["points_by_code_version"] == {code_version(): 2}
    assert 4 <= dataset.rows <= 6  # three pressures per point, a test may be dropped as unusable
    assert np.all((dataset.rolling_friction >= 0.2) & (dataset.rolling_friction <= 0.5))
    lines = results.read_text().count("\n")
    run_sweep(generate.run_calibration_point, tasks, results, workers=1, progress=False)
    assert results.read_text().count("\n") == lines


def test_a_results_file_mixing_two_protocols_is_refused() -> None:
    """Rows of two strain caps would teach two maps at once; the sampled mu_r may differ."""

    def record(**settings):
        base = {"max_axial_strain": 0.15, "particle_count": 1000, "rolling_friction": 0.0}
        return {"result": {"settings": {**base, **settings}}}

    same = [record(rolling_friction=0.1), record(rolling_friction=1.9), {"result": None}]
    assert generate.check_one_protocol(same)["max_axial_strain"] == 0.15
    assert generate.check_one_protocol([]) is None
    with pytest.raises(ConfigError, match=r"max_axial_strain is 0.15 in 1 points, 0.05 in 1"):
        generate.check_one_protocol([record(), record(max_axial_strain=0.05)], "f.jsonl")


def test_the_dataset_keeps_only_earth_material_tests_when_asked(tmp_path) -> None:
    """Reference: the thesis's earth-material ranges (3.2.3), on hand-made records."""
    earth = {"youngs_modulus_pa": 3e8, "resilient_modulus_pa": 3.3e8, "poisson_ratio": 0.3,
             "friction_coefficient": 0.8}  # fmt: skip
    stiff = dict(earth, youngs_modulus_pa=2e10)  # E_ym above 10 GPa
    bulging = dict(earth, poisson_ratio=0.55)  # nu above 0.5
    settings = {"max_axial_strain": 0.15, "particle_count": 1000, "rolling_friction": 0.5}

    def record(key, tests):
        result = {"effective_modulus_pa": 1e9, "friction": 0.5, "stiffness_ratio": 1.0,
                  "settings": settings, "tests": tests, "wall_time_s": 1.0}  # fmt: skip
        return {"key": key, "params": {}, "result": result, "error": None}

    results = tmp_path / "r.jsonl"
    lines = [record("a", [earth, stiff, earth]), record("b", [bulging, earth, earth])]
    results.write_text("".join(json.dumps(r) + "\n" for r in lines))
    everything, provenance = generate.dataset_from_results(results)
    assert everything.rows == 6 and provenance["selection"] == "all tests"
    kept, provenance = generate.dataset_from_results(results, earth_materials=True)
    assert kept.rows == 4 and provenance["tests_outside_selection"] == 2
    assert provenance["selection"]["earth_materials"]["poisson_ratio"] == [0.1, 0.5]
    assert np.all(kept.youngs_modulus == 3e8) and np.all(kept.poisson_ratio == 0.3)
    out = tmp_path / "new folder" / "d.csv"  # made if missing
    assert calibrate_main(["dataset", "--results", str(results), "--out", str(out),
                           "--earth-materials"]) == 0  # fmt: skip
    assert read_dataset_csv(out).rows == 4
