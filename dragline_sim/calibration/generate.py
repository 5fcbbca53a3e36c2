"""The calibration dataset from this engine's virtual triaxial tests, staged as in thesis 3.2.3.

Stage 1 samples (E*, mu, k*) wide: E* log-uniform over 100 MPa-100 GPa, mu log-uniform over
0.36-57.3 and k* uniform over 1-5 (the thesis's stage-one ranges), by a Latin hypercube so that
a few hundred points cover the cube evenly. Beyond the thesis, a fourth micro-parameter, the
rolling-resistance coefficient mu_r, is sampled uniform over 0-2: PFC's clumps or shaped
particles give the thesis's friction coefficients, but this engine's spheres stay below mu_f
about 0.55 without it (README, `bench/triaxial_rolling.py`), so a dataset without mu_r could
not reach the Rangal formation's mu_f = 0.87. Later stages keep the points whose tests gave
properties of real earth materials (3.2.3: E_ym and E_rm 0.01-10 GPa, nu 0.1-0.5, mu_f
0.26-3.7) and sample the box those points span (in the same scales, widened by 10 % of its
width on each side, k* from 0.1 as the thesis's later stages allowed).

Every point is one task of :func:`dragline_sim.sweep.run_sweep` (three tests, at 1, 2 and 3
MPa): results are appended to a JSON Lines file as they finish, so generation resumes where it
stopped and may span sessions. :func:`dataset_from_results` turns the file into the training
table (one row per test) with its provenance.
"""

from __future__ import annotations

import functools
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import qmc

from dragline_sim.calibration.dataset import CalibrationDataset, dataset_from_columns
from dragline_sim.errors import ConfigError
from dragline_sim.files import write_text
from dragline_sim.sweep import Task, load_results

PRESSURES_PA = (1e6, 2e6, 3e6)
# name: (low, high, scale) of the stage-one cube (thesis 3.2.3)
STAGE_ONE = {
    "effective_modulus_pa": (1e8, 1e11, "log"),
    "friction": (0.36, 57.3, "log"),
    "stiffness_ratio": (1.0, 5.0, "linear"),
    "rolling_friction": (0.0, 2.0, "linear"),  # mu_r: beyond the thesis (module docstring)
}
# properties of naturally occurring geomaterials (thesis 3.2.3), used to prune stage one
EARTH_MATERIAL = {
    "youngs_modulus_pa": (1e7, 1e10),
    "resilient_modulus_pa": (1e7, 1e10),
    "poisson_ratio": (0.1, 0.5),
    "friction_coefficient": (0.26, 3.7),
}
LATER_STAGE_MIN_STIFFNESS_RATIO = 0.1
# points generated before results recorded their code version: commit 9e92aa8, whose DEM and
# triaxial code is that of every later commit up to the one that added the record
UNRECORDED_VERSION = "unrecorded (9e92aa8)"
# lower bounds of the refined linear ranges (k*: the thesis's later stages went down to 0.1)
LATER_STAGE_FLOORS = {"stiffness_ratio": LATER_STAGE_MIN_STIFFNESS_RATIO, "rolling_friction": 0.0}


@dataclass(frozen=True)
class Box:
    """Sampling ranges: name -> (low, high, "log" | "linear")."""

    ranges: dict

    def sample(self, count: int, seed: int) -> list[dict]:
        names = list(self.ranges)
        unit = qmc.LatinHypercube(d=len(names), seed=seed).random(count)
        points = []
        for row in unit:
            point = {}
            for u, name in zip(row, names, strict=True):
                low, high, scale = self.ranges[name]
                if scale == "log":
                    point[name] = float(
                        math.exp(math.log(low) + u * (math.log(high) - math.log(low)))
                    )
                else:
                    point[name] = float(low + u * (high - low))
            points.append(point)
        return points


def stage_tasks(stage: int, count: int, box: Box, seed: int = 0, **settings) -> list[Task]:
    """``count`` tasks of ``run_triaxial_point`` sampled in ``box``; keys name the stage and
    the index, so a rerun with the same arguments finds its finished points."""
    if count < 1:
        raise ConfigError(f"a stage needs at least one point, got {count}")
    points = box.sample(count, seed=1000 * stage + seed)
    return [
        Task(
            f"stage{stage}-{i:04d}",
            {**p, "pressures_pa": list(PRESSURES_PA), "seed": i, **settings},
        )
        for i, p in enumerate(points)
    ]


def planned_tasks(plan: dict, **settings) -> list[Task]:
    """The tasks of a targeted stage's plan (:mod:`dragline_sim.calibration.targeting`), keyed
    as :func:`stage_tasks` keys a stage."""
    stage = int(plan["stage"])
    return [
        Task(
            f"stage{stage}-{i:04d}",
            {
                "effective_modulus_pa": p["effective_modulus"],
                "friction": p["friction"],
                "stiffness_ratio": p["stiffness_ratio"],
                "rolling_friction": p["rolling_friction"],
                "pressures_pa": list(PRESSURES_PA),
                "seed": i,
                **settings,
            },
        )
        for i, p in enumerate(plan["points"])
    ]


def stage_of(key: str) -> int:
    """The stage number of a task key (``stage2-0013`` -> 2); 0 for a key of no stage."""
    match = re.fullmatch(r"stage(\d+)-\d+", key)
    return int(match.group(1)) if match else 0


def run_calibration_point(**params) -> dict:
    """The sweep's task: :func:`run_triaxial_point` with the code version that ran it added to
    its result (not to the task's parameters, so that a resumed sweep on newer code still
    recognises its finished points)."""
    from dragline_sim.triaxial.experiment import run_triaxial_point

    version = _loaded_code_version()
    result = run_triaxial_point(**params)
    result["code_version"] = version
    return result


@functools.cache
def _loaded_code_version() -> str:
    """The checkout's version when this process first ran a point. A fresh worker process
    (the local pool's) imports the lab's code then, and keeps running it after the checkout
    moves on; reading the version at each point's end labelled such points with later
    commits. (A long-lived Dask worker that imported the lab earlier, for another sweep,
    runs that older code and still reports the later version.)"""
    from dragline_sim.calibration.calibrator import code_version

    return code_version()


def is_earth_material(test: dict) -> bool:
    return all(low <= test[name] <= high for name, (low, high) in EARTH_MATERIAL.items())


def refined_box(records: Sequence[dict]) -> Box:
    """The box spanned by the points whose tests all gave earth-material properties."""
    kept = [
        {"rolling_friction": 0.0, **r["params"]}  # points of a stage sampled without mu_r
        for r in records
        if r.get("result") and all(is_earth_material(t) for t in r["result"]["tests"])
    ]
    if len(kept) < 2:
        raise ConfigError(
            f"only {len(kept)} finished point(s) gave earth-material properties "
            f"({EARTH_MATERIAL}); run more of the previous stage first"
        )
    ranges = {}
    for name, (_, _, scale) in STAGE_ONE.items():
        values = np.array([k[name] for k in kept], float)
        if scale == "log":
            lo, hi = np.log(values.min()), np.log(values.max())
            pad = 0.1 * max(hi - lo, 1e-3)
            ranges[name] = (float(np.exp(lo - pad)), float(np.exp(hi + pad)), "log")
        else:
            lo, hi = values.min(), values.max()
            pad = 0.1 * max(hi - lo, 1e-3)
            floor = LATER_STAGE_FLOORS.get(name, lo - pad)
            ranges[name] = (float(max(lo - pad, floor)), float(hi + pad), "linear")
    return Box(ranges)


#: triaxial settings that a point samples (a micro-parameter), not part of the lab's protocol
PER_POINT_SETTINGS = ("rolling_friction",)


def check_one_protocol(records: Sequence[dict], source: str | Path = "results") -> dict | None:
    """The triaxial settings the finished points share (the first point's), after checking
    that every point ran the same protocol: rows from two protocols (e.g. two strain caps)
    would teach the model two different maps. Raises ConfigError naming the first setting
    that differs."""
    finished = [r["result"]["settings"] for r in records if (r.get("result") or {}).get("settings")]
    if not finished:
        return None
    first = finished[0]
    for name in sorted(set().union(*finished) - set(PER_POINT_SETTINGS)):
        values: dict[str, int] = {}
        for settings in finished:
            key = json.dumps(settings.get(name), sort_keys=True)
            values[key] = values.get(key, 0) + 1
        if len(values) > 1:
            counts = ", ".join(f"{v} in {n} points" for v, n in values.items())
            raise ConfigError(
                f"{source} mixes triaxial protocols: {name} is {counts}; regenerate the older "
                "points under one protocol, or keep each protocol in its own file"
            )
    return first


def dataset_from_results(
    results_path: str | Path, earth_materials: bool = False
) -> tuple[CalibrationDataset, dict]:
    """One row per finished test of the results file, and its provenance (points, tests,
    core-seconds, the settings and the code version).

    ``earth_materials``: keep only the tests whose properties are those of earth materials
    (:data:`EARTH_MATERIAL`), as the thesis pruned its stage-one results (3.2.3): the
    formations the model calibrates are earth materials, and the sweep's far corners (E* up
    to 100 GPa) would otherwise weigh most in a squared error. The provenance counts the
    tests left out.
    """
    from dragline_sim.calibration.calibrator import code_version

    records = load_results(results_path)
    columns = {
        name: []
        for name in (
            "effective_modulus", "friction", "stiffness_ratio", "rolling_friction",
            "youngs_modulus", "resilient_modulus", "poisson_ratio", "friction_coefficient",
        )
    }  # fmt: skip
    wall = 0.0
    dropped = 0
    outside = 0
    settings = check_one_protocol(records, results_path)
    versions: dict[str, int] = {}
    for record in records:
        result = record["result"]
        wall += float(result.get("wall_time_s", 0.0))
        version = result.get("code_version", UNRECORDED_VERSION)
        versions[version] = versions.get(version, 0) + 1
        for test in result["tests"]:
            values = (
                result["effective_modulus_pa"], result["friction"], result["stiffness_ratio"],
                float(result.get("settings", {}).get("rolling_friction", 0.0)),
                test["youngs_modulus_pa"], test["resilient_modulus_pa"], test["poisson_ratio"],
                test["friction_coefficient"],
            )  # fmt: skip
            if not all(math.isfinite(v) for v in values) or not (
                values[4] > 0 and values[5] > 0 and -1.0 < values[6] < 1.0 and values[7] >= 0
            ):
                dropped += 1  # a test whose curve gave no usable property
                continue
            if earth_materials and not is_earth_material(test):
                outside += 1
                continue
            for name, value in zip(columns, values, strict=True):
                columns[name].append(value)
    if not columns["friction"]:
        raise ConfigError(f"{results_path}: no finished triaxial tests")
    dataset = dataset_from_columns(columns, source=str(results_path))
    provenance = {
        "results": str(results_path),
        "points": len(records),
        "tests": len(columns["friction"]),
        "tests_dropped": dropped,
        "selection": (
            {"earth_materials": {k: list(v) for k, v in EARTH_MATERIAL.items()}}
            if earth_materials
            else "all tests"
        ),
        "tests_outside_selection": outside,
        "core_seconds": wall,
        "settings": settings,
        "points_by_code_version": versions,
        "code_version": code_version(),  # of the checkout that wrote the table
    }
    return dataset, provenance


def point_samples(records: Sequence[dict]) -> list[tuple[dict, dict]]:
    """(micro-parameters, properties averaged over the pressures) of each finished point, in
    the round trip's names: the samples of the secant refinement's first Jacobian."""
    samples = []
    for record in records:
        result = record.get("result")
        if not result:
            continue
        mean = result["mean"]
        parameters = {
            "effective_modulus": result["effective_modulus_pa"],
            "friction": result["friction"],
            "stiffness_ratio": result["stiffness_ratio"],
            "rolling_friction": float(result.get("settings", {}).get("rolling_friction", 0.0)),
        }
        properties = {
            "youngs_modulus": mean["youngs_modulus_pa"],
            "resilient_modulus": mean["resilient_modulus_pa"],
            "poisson_ratio": mean["poisson_ratio"],
            "friction_coefficient": mean["friction_coefficient"],
        }
        values = [*parameters.values(), *properties.values()]
        if all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            samples.append((parameters, properties))
    return samples


def write_provenance(path: str | Path, provenance: dict) -> Path:
    path = Path(path)
    write_text(path, json.dumps(provenance, indent=2) + "\n")
    return path
