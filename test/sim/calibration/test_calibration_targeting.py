"""Later stages aimed at earth-material properties through a forward surrogate.

Reference: an analytic forward map from micro-parameters to properties (written below, smooth,
with a third of the stage-one cube outside the thesis's earth-material ranges), so that the
properties of every planned point are known exactly without running the lab; and the
earth-material ranges of thesis 3.2.3.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from dragline_sim.calibration import generate, targeting
from dragline_sim.calibration.cli import main as calibrate_main
from dragline_sim.errors import ConfigError
from dragline_sim.sweep import load_results


def analytic_properties(e_star, mu, k_star, mu_r):
    """E_ym (Pa), nu, mu_f of a made-up but smooth material law: E_ym a third of E* softened by
    k*, nu rising with k*, mu_f saturating in mu and rising with mu_r."""
    youngs = e_star / (3.0 * (1.0 + 0.2 * (k_star - 1.0)))
    poisson = 0.1 * (k_star - 1.0)
    friction = 0.3 + 0.25 * np.tanh(mu / 2.0) + 0.2 * mu_r
    return youngs, poisson, friction


def _samples(count, seed=0):
    box = generate.Box(generate.STAGE_ONE)
    samples = []
    for p in box.sample(count, seed=seed):
        e, n, f = analytic_properties(
            p["effective_modulus_pa"], p["friction"], p["stiffness_ratio"], p["rolling_friction"]
        )
        parameters = {
            "effective_modulus": p["effective_modulus_pa"],
            "friction": p["friction"],
            "stiffness_ratio": p["stiffness_ratio"],
            "rolling_friction": p["rolling_friction"],
        }
        samples.append((parameters, {"youngs_modulus": e, "poisson_ratio": n,
                                     "friction_coefficient": f}))  # fmt: skip
    return samples


def _earth_like(e, n, f):
    box = generate.EARTH_MATERIAL
    return (
        (box["youngs_modulus_pa"][0] <= e) & (e <= box["youngs_modulus_pa"][1])
        & (box["poisson_ratio"][0] <= n) & (n <= box["poisson_ratio"][1])
        & (box["friction_coefficient"][0] <= f) & (f <= box["friction_coefficient"][1])
    )  # fmt: skip


def _true_properties(points):
    p = np.array([[q[name] for name in targeting.PARAMETERS] for q in points])
    return analytic_properties(p[:, 0], p[:, 1], p[:, 2], p[:, 3])


def test_the_plan_lands_on_earth_materials_and_spreads_over_them() -> None:
    """Of a uniform sample of the cube about two thirds are earth-like under the analytic law;
    of the planned points nearly all are, and their moduli cover the reachable decades."""
    plan = targeting.targeted_plan(_samples(120), count=60, stage=2, candidates=5000)
    e, n, f = _true_properties(plan["points"])
    uniform = _samples(2000, seed=7)
    ue, un, uf = _true_properties([p for p, _ in uniform])
    assert np.mean(_earth_like(ue, un, uf)) < 0.75
    assert np.mean(_earth_like(e, n, f)) >= 0.95
    # Latin-hypercube targets over the reached box: each third of every property's range
    # (E_ym in its logarithm) holds a fair share of the points
    box = plan["earth_box"]
    for values, (low, high) in (
        (np.log(e), np.log(box["youngs_modulus_pa"])),
        (n, box["poisson_ratio"]),
        (f, box["friction_coefficient"]),
    ):
        counts = np.histogram(values, bins=np.linspace(low, high, 4))[0]
        assert counts.min() >= 0.15 * len(e), counts
    # each point is near its own target (not just any earth-like candidate): the median
    # distance, in widths of the box, is a small part of the box
    targets = np.array([[t[name] for name in targeting.PROPERTIES] for t in plan["targets"]])
    truth = np.column_stack([np.log(e), n, f])
    targets[:, 0] = np.log(targets[:, 0])
    widths = np.array([np.log(box["youngs_modulus_pa"][1] / box["youngs_modulus_pa"][0]),
                       np.diff(box["poisson_ratio"])[0],
                       np.diff(box["friction_coefficient"])[0]])  # fmt: skip
    distance = np.linalg.norm((truth - targets) / widths, axis=1)
    assert np.median(distance) < 0.1
    # the surrogate is near the law: 5-fold cross-validated errors
    assert plan["cv_rmse"]["ln_youngs_modulus"] < 0.1
    assert plan["cv_rmse"]["poisson_ratio"] < 0.02
    assert plan["fitted_points"] == 120
    assert len({json.dumps(p, sort_keys=True) for p in plan["points"]}) == 60  # no repeats


def test_the_plan_does_not_depend_on_the_order_points_finished() -> None:
    """Several workers finish points in another order each run; a re-made plan is the same."""
    samples = _samples(80)
    shuffled = [samples[i] for i in np.random.default_rng(5).permutation(len(samples))]
    first = targeting.targeted_plan(samples, count=20, stage=2, candidates=3000)
    assert targeting.targeted_plan(shuffled, count=20, stage=2, candidates=3000) == first


def test_a_plan_is_read_back_on_resume_and_guards_its_count(tmp_path) -> None:
    path = targeting.plan_path(tmp_path / "results.jsonl", 2)
    assert path.name == "results.stage2_plan.json"
    plan, made = targeting.load_or_make_plan(path, _samples(60), 12, 2)
    assert made and path.exists()
    # more earlier points since: the stage still runs the points it planned
    again, made = targeting.load_or_make_plan(path, _samples(90, seed=3), 12, 2)
    assert not made and again == json.loads(json.dumps(plan))
    tasks = generate.planned_tasks(again, particle_count=300)
    assert [t.key for t in tasks] == [f"stage2-{i:04d}" for i in range(12)]
    assert tasks[3].params["effective_modulus_pa"] == plan["points"][3]["effective_modulus"]
    assert tasks[3].params["seed"] == 3 and tasks[3].params["particle_count"] == 300
    with pytest.raises(ConfigError, match="keep the plan's count"):
        targeting.load_or_make_plan(path, _samples(60), 13, 2)
    with pytest.raises(ConfigError, match="keep the plan's count"):
        targeting.load_or_make_plan(path, _samples(60), 12, 2, seed=1)
    path.write_text("[1, 2]")
    with pytest.raises(ConfigError, match="not a readable stage plan"):
        targeting.load_or_make_plan(path, _samples(60), 12, 2)
    path.write_text("{not json")
    with pytest.raises(ConfigError, match="not a readable stage plan"):
        targeting.load_or_make_plan(path, _samples(60), 12, 2)


def test_too_few_earlier_points_is_a_clear_error() -> None:
    with pytest.raises(ConfigError, match="at least 20 finished points"):
        targeting.targeted_plan(_samples(10), count=5, stage=2)


def test_stage_of_a_key() -> None:
    assert generate.stage_of("stage2-0013") == 2
    assert generate.stage_of("stage12-0000") == 12
    assert generate.stage_of("seed=3") == 0


def test_generate_stage_two_plans_from_stage_one_and_runs_the_plan(tmp_path) -> None:
    """The CLI end to end: stage-one records (analytic properties) in a results file, then
    ``generate --stage 2`` writes the plan, runs its one point in the real lab (300 spheres)
    and appends it; a rerun reads the plan back and runs nothing; with the plan removed, the
    plan is made again from the stage-one records alone (not the stage-two point now in the
    file), and so it is the same and the finished point is recognised."""
    results = tmp_path / "results.jsonl"
    with results.open("w") as out:
        for i, (p, q) in enumerate(_samples(40)):
            params = {"effective_modulus_pa": p["effective_modulus"], "friction": p["friction"],
                      "stiffness_ratio": p["stiffness_ratio"],
                      "rolling_friction": p["rolling_friction"]}  # fmt: skip
            result = {
                "effective_modulus_pa": p["effective_modulus"], "friction": p["friction"],
                "stiffness_ratio": p["stiffness_ratio"],
                "settings": {"rolling_friction": p["rolling_friction"]},
                "mean": {"youngs_modulus_pa": q["youngs_modulus"],
                         "resilient_modulus_pa": q["youngs_modulus"],
                         "poisson_ratio": q["poisson_ratio"],
                         "friction_coefficient": q["friction_coefficient"]},
                "tests": [],
            }  # fmt: skip
            record = {"key": f"stage1-{i:04d}", "params": params, "result": result,
                      "wall_time_s": 1.0, "finished_at": "", "error": None,
                      "traceback": None}  # fmt: skip
            out.write(json.dumps(record) + "\n")
    argv = ["generate", "--stage", "2", "--points", "1", "--results", str(results),
            "--particles", "300", "--no-progress"]  # fmt: skip
    assert calibrate_main(argv) == 0
    plan = json.loads(targeting.plan_path(results, 2).read_text())
    assert plan["fitted_points"] == 40 and len(plan["points"]) == 1
    records = load_results(results)
    assert [r["key"] for r in records][-1] == "stage2-0000"
    stage_two = records[-1]
    assert stage_two["result"] and len(stage_two["result"]["tests"]) == 3
    assert stage_two["params"]["friction"] == plan["points"][0]["friction"]
    assert calibrate_main(argv) == 0  # resumes: nothing to run, the plan read back
    assert len(load_results(results)) == 41
    targeting.plan_path(results, 2).unlink()
    assert calibrate_main(argv) == 0
    assert json.loads(targeting.plan_path(results, 2).read_text()) == plan
    assert len(load_results(results)) == 41
