"""Later sampling stages aimed at earth-material properties through a forward surrogate.

Thesis 3.2.3 ran its stages two and three "within the target ranges" of micro-parameters that
stage one showed to give earth-material properties. Done as a box (:func:`generate.refined_box`),
that refines nothing here: with four micro-parameters and the thesis's wide earth-material
ranges, about three in four stage-one points qualify and their box is the whole stage-one cube
(70 of the first 90 points; the box came out wider than the cube). So the later stages choose
each point instead:

1. A **forward surrogate** maps micro-parameters (ln E*, ln mu, k*, mu_r, each scaled to the
   stage-one cube) to the point's mean properties (ln E_ym, nu, mu_f): a thin-plate-spline
   radial basis function (``scipy.interpolate.RBFInterpolator``, linear tail) fitted to the
   finished points of the earlier stages, its smoothing picked by 5-fold cross-validation.
   The forward map is a function (one set of contact parameters gives one material), so it
   is well posed where the inverse map, which the calibration model learns, is not.
2. **Candidates**: a Latin hypercube of micro-parameter points in the stage-one cube (the
   surrogate's data; outside it the surrogate would extrapolate), their properties predicted.
3. **Targets**: a Latin hypercube over the earth-material box of properties (ln E_ym, nu,
   mu_f; thesis 3.2.3), cut to the range of the candidates predicted inside it. Each target,
   in turn, takes the unused one of those candidates nearest to it in property space (scaled
   by the box's widths); a target in a corner no material reaches takes the nearest that is
   reached, so the points gather along the edge of what the cube can give. The resilient
   modulus, which the earth-material pruning also bounds, is not targeted apart: in the 510
   stage-one tests it differs from E_ym by a median 2.7 % (9.3 % at the 90th percentile).

The points so chosen spread over the properties a formation can have, where the calibration
model will be asked; the dataset keeps its stage-one points for the rest of the cube.

A stage's plan (targets, chosen points, predicted properties, surrogate's cross-validated
error) is written to a JSON file beside the results when the stage starts, and read back when
it resumes, so that a resumed stage runs the same points whatever was added to the file since.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.interpolate import RBFInterpolator
from scipy.spatial import cKDTree
from scipy.stats import qmc

from dragline_sim.errors import ConfigError
from dragline_sim.files import write_json

__all__ = [
    "PARAMETERS",
    "PROPERTIES",
    "ForwardSurrogate",
    "fit_forward_surrogate",
    "load_or_make_plan",
    "plan_path",
    "targeted_plan",
]

PLAN_VERSION = 1
#: micro-parameters, in the order of the surrogate's inputs (the round trip's names)
PARAMETERS = ("effective_modulus", "friction", "stiffness_ratio", "rolling_friction")
#: properties the surrogate predicts, in order; Young's modulus in its logarithm
PROPERTIES = ("youngs_modulus", "poisson_ratio", "friction_coefficient")
_SMOOTHING_GRID = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)
_FOLDS = 5
_CANDIDATES = 20_000
_DIGITS = 6  # significant digits of a planned micro-parameter (a plan reads back exactly)


def _cube() -> dict:
    from dragline_sim.calibration.generate import STAGE_ONE

    return {
        "effective_modulus": STAGE_ONE["effective_modulus_pa"],
        "friction": STAGE_ONE["friction"],
        "stiffness_ratio": STAGE_ONE["stiffness_ratio"],
        "rolling_friction": STAGE_ONE["rolling_friction"],
    }


def _to_unit(parameters: np.ndarray) -> np.ndarray:
    """Micro-parameters (M, 4) in SI -> the unit cube of the stage-one ranges and scales."""
    unit = np.empty_like(parameters, dtype=float)
    for c, name in enumerate(PARAMETERS):
        low, high, scale = _cube()[name]
        if scale == "log":
            unit[:, c] = (np.log(parameters[:, c]) - math.log(low)) / (
                math.log(high) - math.log(low)
            )
        else:
            unit[:, c] = (parameters[:, c] - low) / (high - low)
    return unit


def _from_unit(unit: np.ndarray) -> np.ndarray:
    parameters = np.empty_like(unit)
    for c, name in enumerate(PARAMETERS):
        low, high, scale = _cube()[name]
        if scale == "log":
            parameters[:, c] = np.exp(math.log(low) + unit[:, c] * (math.log(high) - math.log(low)))
        else:
            parameters[:, c] = low + unit[:, c] * (high - low)
    return parameters


def _property_space(properties: np.ndarray) -> np.ndarray:
    """Properties (M, 3) SI -> (ln E_ym, nu, mu_f)."""
    out = np.array(properties, dtype=float)
    out[:, 0] = np.log(out[:, 0])
    return out


class ForwardSurrogate:
    """Micro-parameters -> mean properties of a point (:func:`fit_forward_surrogate`).

    ``smoothing``: the RBF smoothing chosen; ``cv_rmse``: its 5-fold cross-validated RMSE of
    (ln E_ym, nu, mu_f), one figure per property.
    """

    def __init__(self, unit_x: np.ndarray, y: np.ndarray, smoothing: float, cv_rmse: np.ndarray):
        self.smoothing = float(smoothing)
        self.cv_rmse = np.asarray(cv_rmse, dtype=float)
        self.points = len(unit_x)
        self._rbf = RBFInterpolator(
            unit_x, y, kernel="thin_plate_spline", smoothing=smoothing, degree=1
        )

    def predict(self, parameters: np.ndarray) -> np.ndarray:
        """(M, 4) micro-parameters SI -> (M, 3) properties: E_ym (Pa), nu, mu_f."""
        out = self._rbf(_to_unit(np.asarray(parameters, dtype=float)))
        out[:, 0] = np.exp(out[:, 0])
        return out


def _samples_arrays(samples: Sequence[tuple[dict, dict]]) -> tuple[np.ndarray, np.ndarray]:
    """Finite samples as arrays, sorted by their micro-parameters: a results file lists points
    in the order they finished, which differs between runs with several workers, and the
    folds and the fit must not."""
    x = np.array([[p[name] for name in PARAMETERS] for p, _ in samples], dtype=float)
    y = np.array([[q[name] for name in PROPERTIES] for _, q in samples], dtype=float)
    keep = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(y), axis=1) & (y[:, 0] > 0)
    x, y = x[keep], y[keep]
    order = np.lexsort(x.T[::-1])
    return x[order], y[order]


def fit_forward_surrogate(samples: Sequence[tuple[dict, dict]], seed: int = 0) -> ForwardSurrogate:
    """The surrogate of ``samples`` ((micro-parameters, mean properties) per point, as
    :func:`~dragline_sim.calibration.generate.point_samples` gives them)."""
    x, y = _samples_arrays(samples)
    if len(x) < 4 * _FOLDS:
        raise ConfigError(
            f"a targeted stage needs at least {4 * _FOLDS} finished points of the earlier stages "
            f"to fit its surrogate, got {len(x)}; run more of the previous stage first"
        )
    unit_x = _to_unit(x)
    target = _property_space(y)
    scale = target.std(axis=0)
    scale[scale == 0] = 1.0
    folds = np.random.default_rng(seed).permutation(len(x)) % _FOLDS
    best = None
    for smoothing in _SMOOTHING_GRID:
        squared = np.zeros(target.shape[1])
        for k in range(_FOLDS):
            train, test = folds != k, folds == k
            rbf = RBFInterpolator(
                unit_x[train], target[train], kernel="thin_plate_spline",
                smoothing=smoothing, degree=1,
            )  # fmt: skip
            squared += ((rbf(unit_x[test]) - target[test]) ** 2).sum(axis=0)
        rmse = np.sqrt(squared / len(x))
        score = float(np.mean(rmse / scale))
        if best is None or score < best[0]:
            best = (score, smoothing, rmse)
    _, smoothing, rmse = best
    return ForwardSurrogate(unit_x, target, smoothing, rmse)


def _round(value: float) -> float:
    return float(f"{value:.{_DIGITS}g}")


def targeted_plan(
    samples: Sequence[tuple[dict, dict]],
    count: int,
    stage: int,
    seed: int = 0,
    candidates: int = _CANDIDATES,
) -> dict:
    """Plan ``count`` points of a later stage from the earlier stages' ``samples``.

    Returns a JSON-ready dict: ``points`` (micro-parameters, SI, the round trip's names),
    ``targets`` and ``predicted`` (E_ym Pa, nu, mu_f of each point), the surrogate's
    ``smoothing`` and ``cv_rmse`` (ln E_ym, nu, mu_f), ``earth_box`` (the target box used) and
    how many earlier points it was fitted to.
    """
    from dragline_sim.calibration.generate import EARTH_MATERIAL

    if count < 1:
        raise ConfigError(f"a stage needs at least one point, got {count}")
    if candidates < count:
        raise ConfigError(f"candidates ({candidates}) must be at least the points ({count})")
    surrogate = fit_forward_surrogate(samples, seed=seed)
    unit = qmc.LatinHypercube(d=len(PARAMETERS), seed=1000 * stage + seed).random(candidates)
    parameters = _from_unit(unit)
    predicted = surrogate.predict(parameters)
    space = _property_space(predicted)
    # the earth-material box (3.2.3) in (ln E_ym, nu, mu_f), cut to what the candidates reach
    earth = np.array(
        [
            [math.log(v) for v in EARTH_MATERIAL["youngs_modulus_pa"]],
            list(EARTH_MATERIAL["poisson_ratio"]),
            list(EARTH_MATERIAL["friction_coefficient"]),
        ]
    )
    inside = np.all((space >= earth[:, 0]) & (space <= earth[:, 1]), axis=1)
    if inside.sum() < count:
        raise ConfigError(
            f"the surrogate predicts earth-material properties for only {int(inside.sum())} of "
            f"{candidates} candidates, fewer than the {count} points asked for"
        )
    # the candidates inside lie in the earth box, so their range is the box cut to the reach
    box = np.column_stack([space[inside].min(axis=0), space[inside].max(axis=0)])
    width = box[:, 1] - box[:, 0]
    width[width <= 0] = 1.0
    targets = box[:, 0] + qmc.LatinHypercube(
        d=len(PROPERTIES), seed=1000 * stage + seed + 1
    ).random(count) * (box[:, 1] - box[:, 0])
    pool = np.flatnonzero(inside)
    tree = cKDTree(space[pool] / width)
    used = np.zeros(len(pool), dtype=bool)
    chosen = []
    for target in targets:
        k = min(len(pool), 64)
        while True:
            _, nearest = tree.query(target / width, k=k)
            free = [n for n in np.atleast_1d(nearest) if not used[n]]
            if free or k == len(pool):
                break
            k = min(len(pool), 4 * k)
        used[free[0]] = True
        chosen.append(pool[free[0]])
    chosen = np.array(chosen)
    points = [
        {name: _round(v) for name, v in zip(PARAMETERS, row, strict=True)}
        for row in parameters[chosen]
    ]
    target_si = targets.copy()
    target_si[:, 0] = np.exp(target_si[:, 0])
    return {
        "version": PLAN_VERSION,
        "stage": stage,
        "seed": seed,
        "count": count,
        "candidates": candidates,
        "fitted_points": surrogate.points,
        "smoothing": surrogate.smoothing,
        "cv_rmse": dict(
            zip(
                ("ln_youngs_modulus", "poisson_ratio", "friction_coefficient"),
                surrogate.cv_rmse.tolist(),
                strict=True,
            )
        ),  # fmt: skip
        "earth_box": {
            "youngs_modulus_pa": [math.exp(box[0, 0]), math.exp(box[0, 1])],
            "poisson_ratio": box[1].tolist(),
            "friction_coefficient": box[2].tolist(),
        },
        "points": points,
        "targets": [dict(zip(PROPERTIES, row, strict=True)) for row in target_si.tolist()],
        "predicted": [
            dict(zip(PROPERTIES, row, strict=True)) for row in predicted[chosen].tolist()
        ],
    }


def plan_path(results: str | Path, stage: int) -> Path:
    """Where a stage's plan lives: beside the results, ``<results stem>.stage<N>_plan.json``."""
    results = Path(results)
    return results.with_name(f"{results.stem}.stage{stage}_plan.json")


def load_or_make_plan(
    path: str | Path,
    samples: Sequence[tuple[dict, dict]],
    count: int,
    stage: int,
    seed: int = 0,
) -> tuple[dict, bool]:
    """The stage's plan at ``path`` if there is one (checked against count, stage and seed),
    else a new one from ``samples``, written there. Returns (plan, made_now)."""
    path = Path(path)
    if path.exists():
        try:
            plan = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ConfigError(f"{path}: not a readable stage plan ({exc})") from exc
        if not isinstance(plan, dict) or not isinstance(plan.get("points"), list):
            raise ConfigError(f"{path}: not a readable stage plan (no list of points)")
        asked = {"version": PLAN_VERSION, "stage": stage, "seed": seed, "count": count}
        found = {name: plan.get(name) for name in asked}
        if found != asked:
            raise ConfigError(
                f"{path} plans {found}, this run asks for {asked}; keep the plan's count and "
                "seed to resume the stage, or move the plan away to plan anew"
            )
        return plan, False
    plan = targeted_plan(samples, count, stage, seed)
    write_json(path, plan, indent=1)
    return plan, True
