"""Calibrate a formation and check it in the simulator: the round trip of thesis 3.2.5.

Given a formation's measured properties, the calibration model predicts the DEM
micro-parameters; a virtual triaxial test with them gives the properties back, scored as
Table 3.4 scores them: ``% error = (measured - simulated) / measured * 100`` for E_ym, E_sm
(eq. 3.27 as the thesis evaluates it), Poisson's ratio and mu_f.

Beyond the thesis, the gap is then closed in the simulator itself, by one of two refinements:

- ``"secant"`` (the default): Newton steps on the micro-parameters from the best point so far,
  with a Jacobian first fitted to the dataset's triaxial points nearest the target and then
  corrected by Broyden's update after each new point (:mod:`dragline_sim.calibration.secant`).
  It does not ask the model again, so it is not bounded by the model's error.
- ``"model"``: each refinement asks the model for the parameters of *corrected* properties,
  the target scaled by target / simulated for the moduli and mu_f and shifted by target -
  simulated for Poisson's ratio, so that a model that is biased but monotone still walks the
  simulated properties onto the target.

Every step is a full triaxial point (three pressures); the step with the smallest worst error
is the answer.

The core, :func:`round_trip`, takes the model's ``predict`` and the simulator as plain
callables; :func:`triaxial_properties` is the simulator the CLI passes (``dragline calibrate
formation``).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from dragline_sim.calibration import secant
from dragline_sim.calibration.errors import CalibrationDataError
from dragline_sim.calibration.features import thesis_poisson_ratio, thesis_shear_modulus

__all__ = [
    "PROPERTIES",
    "SCORED",
    "TABLE_3_4",
    "RoundTripStep",
    "best_step",
    "corrected_query",
    "property_errors_pct",
    "round_trip",
    "round_trip_markdown",
    "triaxial_properties",
    "with_shear_modulus",
]

PROPERTIES = ("youngs_modulus", "resilient_modulus", "poisson_ratio", "friction_coefficient")
SCORED = ("youngs_modulus", "shear_modulus", "poisson_ratio", "friction_coefficient")
# Table 3.4 (Rangal formation): measured, the thesis's simulated value and its % error, SI
# units, Poisson's ratio positive (the thesis prints v_pr = -nu: -0.36 and -0.43).
TABLE_3_4 = MappingProxyType(
    {
        "youngs_modulus": (0.280e9, 0.257e9, 8.21),
        "shear_modulus": (0.215e9, 0.225e9, -4.46),
        "poisson_ratio": (0.36, 0.43, -19.4),
        "friction_coefficient": (0.87, 0.81, 7.24),
    }
)
NU_RANGE = (0.01, 0.49)  # a corrected query's Poisson's ratio stays physical


@dataclass(frozen=True)
class RoundTripStep:
    """One triaxial point of the round trip.

    Attributes:
        query: the properties the model was asked for (SI, positive nu).
        parameters: the micro-parameters it predicted (SI).
        simulated: the properties the triaxial test gave (SI; with ``shear_modulus``).
        errors_pct: Table 3.4's % error per scored property.
    """

    query: Mapping[str, float]
    parameters: Mapping[str, float]
    simulated: Mapping[str, float]
    errors_pct: Mapping[str, float]

    @property
    def worst_error_pct(self) -> float:
        return float(max(abs(e) for e in self.errors_pct.values()))

    def as_dict(self) -> dict[str, Any]:
        return {
            "query": dict(self.query),
            "parameters": dict(self.parameters),
            "simulated": dict(self.simulated),
            "errors_pct": dict(self.errors_pct),
            "worst_error_pct": self.worst_error_pct,
        }


def with_shear_modulus(properties: Mapping[str, float]) -> dict[str, float]:
    """The properties plus E_sm by eq. 3.27 as the thesis evaluates it (Pa)."""
    shear = thesis_shear_modulus(
        properties["youngs_modulus"], thesis_poisson_ratio(properties["poisson_ratio"])
    )
    return {**properties, "shear_modulus": float(shear)}


def property_errors_pct(measured: Mapping[str, float], simulated: Mapping[str, float]):
    """Table 3.4's % error, (measured - simulated) / measured * 100, per scored property."""
    m, s = with_shear_modulus(measured), with_shear_modulus(simulated)
    return {name: float((m[name] - s[name]) / m[name] * 100.0) for name in SCORED}


def corrected_query(
    query: Mapping[str, float], target: Mapping[str, float], simulated: Mapping[str, float]
) -> dict[str, float]:
    """The next properties to ask the model for: moduli and mu_f times target / simulated,
    Poisson's ratio plus target - simulated (kept within NU_RANGE)."""
    out = {}
    for name in PROPERTIES:
        if name == "poisson_ratio":
            value = query[name] + target[name] - simulated[name]
            out[name] = float(np.clip(value, *NU_RANGE))
        else:
            if not simulated[name] > 0:
                raise CalibrationDataError(
                    f"the triaxial test gave {name} = {simulated[name]}; cannot correct by ratio"
                )
            out[name] = float(query[name] * target[name] / simulated[name])
    return out


def round_trip(
    target: Mapping[str, float],
    predict: Callable[[Mapping[str, float]], Mapping[str, float]],
    simulate: Callable[[Mapping[str, float]], Mapping[str, float]],
    refinements: int = 3,
    progress: Callable[[int, RoundTripStep], None] | None = None,
    *,
    method: Literal["secant", "model"] = "secant",
    samples: Sequence[tuple[Mapping[str, float], Mapping[str, float]]] | None = None,
    trust_radius: float = secant.DEFAULT_TRUST_RADIUS,
) -> list[RoundTripStep]:
    """The model's prediction and ``refinements`` refined ones, each run in the simulator.

    Args:
        target: measured properties (keys :data:`PROPERTIES`, SI, positive nu).
        predict: properties -> micro-parameters (the calibration model's ``predict``).
        simulate: micro-parameters -> properties (keys :data:`PROPERTIES`).
        refinements: triaxial points after the first (0: the ML prediction alone).
        progress: called with (step index, step) after each step.
        method: ``"secant"`` or ``"model"`` (module docstring).
        samples: (micro-parameters, properties) of finished triaxial points, for the secant's
            first Jacobian (:func:`dragline_sim.calibration.generate.point_samples`).
        trust_radius: the secant's longest step, in unit coordinates.
    """
    missing = [p for p in PROPERTIES if p not in target]
    if missing:
        raise CalibrationDataError(f"target properties lack {missing} (SI units)")
    if refinements < 0:
        raise CalibrationDataError(f"refinements must be >= 0, got {refinements}")
    if method not in ("secant", "model"):
        raise CalibrationDataError(f"method must be 'secant' or 'model', got {method!r}")
    query = {p: float(target[p]) for p in PROPERTIES}
    parameters = _valid_prediction(predict, query)
    if parameters is None:
        raise CalibrationDataError(f"the model predicts invalid micro-parameters for {query}")
    if method == "secant":
        return _secant_round_trip(
            target, query, parameters, simulate, refinements, progress, samples or (),
            trust_radius,
        )  # fmt: skip
    steps: list[RoundTripStep] = []
    for index in range(refinements + 1):
        simulated = _run_step(target, query, parameters, simulate, steps, progress)
        if index == refinements:
            break
        corrected = corrected_query(query, target, simulated)
        for _ in range(MAX_HALVINGS + 1):  # a step the model cannot answer is halved
            parameters = _valid_prediction(predict, corrected)
            if parameters is not None:
                break
            corrected = {p: 0.5 * (query[p] + corrected[p]) for p in PROPERTIES}
        if parameters is None:
            break  # no valid prediction near the corrected query: stop refining
        query = corrected
    return steps


MAX_HALVINGS = 4


def _run_step(target, query, parameters, simulate, steps, progress) -> dict[str, float]:
    """One triaxial point: simulate, score, append to ``steps``, report; the properties."""
    simulated = {p: float(v) for p, v in simulate(parameters).items()}
    step = RoundTripStep(query, parameters, simulated, property_errors_pct(target, simulated))
    steps.append(step)
    if progress is not None:
        progress(len(steps) - 1, step)
    return simulated


def _secant_round_trip(target, query, parameters, simulate, refinements, progress, samples, radius):
    # fitted before any triaxial run, so that too few samples fail fast
    jacobian = secant.local_jacobian(samples, target) if refinements else None
    steps: list[RoundTripStep] = []
    base = None
    for index in range(refinements + 1):
        simulated = _run_step(target, query, parameters, simulate, steps, progress)
        if base is not None:  # Broyden: the Jacobian now maps the step taken onto its change
            jacobian = secant.broyden_update(
                jacobian,
                secant.to_unit(parameters) - secant.to_unit(base.parameters),
                secant.residual(simulated, target) - secant.residual(base.simulated, target),
            )
        if index == refinements:
            break
        base = best_step(steps)
        unit = secant.to_unit(base.parameters)
        move = secant.bounded_step(jacobian, secant.residual(base.simulated, target), unit, radius)
        parameters = secant.from_unit(unit + move)
    return steps


def _valid_prediction(predict, query) -> dict[str, float] | None:
    """The model's parameters for ``query``, or None if any is not physical (a tree model
    asked far outside its data can return a negative modulus)."""
    parameters = {k: float(v) for k, v in predict(query).items()}
    valid = all(np.isfinite(v) for v in parameters.values()) and (
        parameters["effective_modulus"] > 0
        and parameters.get("friction", 0.0) >= 0
        and parameters.get("stiffness_ratio", 1.0) > 0
        and parameters.get("rolling_friction", 0.0) >= 0
    )
    return parameters if valid else None


def best_step(steps: list[RoundTripStep]) -> RoundTripStep:
    """The step with the smallest worst |% error|."""
    return min(steps, key=lambda s: s.worst_error_pct)


def triaxial_properties(
    pressures_pa=(1e6, 2e6, 3e6),
    seed: int = 0,
    checkpoint: str | Path | None = None,
    **settings: Any,
) -> Callable[[Mapping[str, float]], dict[str, float]]:
    """The simulator for :func:`round_trip`: one triaxial point (``run_triaxial_point``) at
    the given micro-parameters, its properties averaged over the pressures. ``settings``:
    TriaxialSettings overrides (e.g. ``particle_count``).

    With ``checkpoint`` (a sweep results file) each point is a one-task sweep
    (:func:`dragline_sim.sweep.run_sweep`) keyed by a digest of its arguments: a finished
    point is read back instead of run again, so a killed round trip resumes where it stopped
    and goes on from the points it had.
    """
    from dragline_sim.triaxial.experiment import run_triaxial_point

    def arguments(parameters: Mapping[str, float]) -> dict[str, Any]:
        return {
            "effective_modulus_pa": float(parameters["effective_modulus"]),
            "friction": float(parameters["friction"]),
            "stiffness_ratio": float(parameters.get("stiffness_ratio", 1.0)),
            "pressures_pa": [float(p) for p in pressures_pa],
            "seed": int(seed),
            **{"rolling_friction": float(parameters.get("rolling_friction", 0.0)), **settings},
        }

    def simulate(parameters: Mapping[str, float]) -> dict[str, float]:
        kwargs = arguments(parameters)
        if checkpoint is None:
            point = run_triaxial_point(**kwargs)
        else:
            point = _checkpointed_point(run_triaxial_point, kwargs, Path(checkpoint))
        mean = point["mean"]
        return {
            "youngs_modulus": mean["youngs_modulus_pa"],
            "resilient_modulus": mean["resilient_modulus_pa"],
            "poisson_ratio": mean["poisson_ratio"],
            "friction_coefficient": mean["friction_coefficient"],
        }

    return simulate


def _checkpointed_point(run_point, kwargs: dict[str, Any], path: Path) -> dict[str, Any]:
    """``run_point(**kwargs)`` through a one-task sweep on ``path``; its result."""
    from dragline_sim.sweep import Task, load_results, run_sweep

    digest = hashlib.sha256(json.dumps(kwargs, sort_keys=True).encode()).hexdigest()[:16]
    task = Task(f"round-trip-{digest}", kwargs)
    records = run_sweep(run_point, [task], path, workers=1, progress=False)
    if records:
        return records[0]["result"]
    failed = [r for r in load_results(path, include_failed=True) if r["key"] == task.key]
    error = failed[-1].get("error") if failed else "no record written"
    raise CalibrationDataError(f"the triaxial point {kwargs} failed: {error}")


_LABELS = {
    "youngs_modulus": ("E_ym (GPa)", 1e-9),
    "shear_modulus": ("E_sm (GPa)", 1e-9),
    "poisson_ratio": ("nu", 1.0),
    "friction_coefficient": ("mu_f", 1.0),
}


def round_trip_markdown(
    target: Mapping[str, float],
    steps: list[RoundTripStep],
    method: str | None = None,
    outside_training: Sequence[str] = (),
) -> str:
    """Table 3.4 beside each step of the round trip (``method``: the refinement used;
    ``outside_training``: why the target lies outside the model's training data, if it does)."""
    measured = with_shear_modulus(target)
    head = ["| property | measured | thesis (Table 3.4) | thesis % error |"]
    rule = ["|---|---|---|---|"]
    for k in range(len(steps)):
        head.append(f" step {k} | step {k} % error |")
        rule.append("---|---|")
    lines = [
        "# Formation round trip (thesis 3.2.5, Table 3.4)",
        "",
        "Step 0 is the calibration model's prediction alone; later steps refine it in the "
        "simulator (dragline_sim/calibration/roundtrip.py"
        + (f", refinement: {method}" if method else "")
        + "). % error = (measured - simulated) / measured * 100, as Table 3.4 prints it.",
        "",
        "".join(head),
        "".join(rule),
    ]
    for name in SCORED:
        label, scale = _LABELS[name]
        thesis_value, thesis_error = TABLE_3_4[name][1:]
        row = f"| {label} | {measured[name] * scale:.4g} | {thesis_value * scale:.4g} | "
        row += f"{thesis_error:+.2f} |"
        for step in steps:
            simulated = with_shear_modulus(step.simulated)[name] * scale
            row += f" {simulated:.4g} | {step.errors_pct[name]:+.2f} |"
        lines.append(row)
    lines += [
        "",
        "| step | E* (GPa) | mu | k* | mu_r | worst abs % error |",
        "|---|---|---|---|---|---|",
    ]
    for k, step in enumerate(steps):
        p = step.parameters
        lines.append(
            f"| {k} | {p['effective_modulus'] * 1e-9:.4g} | {p['friction']:.4g} | "
            f"{p.get('stiffness_ratio', 1.0):.4g} | {p.get('rolling_friction', 0.0):.4g} | "
            f"{step.worst_error_pct:.2f} |"
        )
    best = steps.index(best_step(steps))
    lines += ["", f"Best: step {best} (worst |error| {steps[best].worst_error_pct:.2f} %)."]
    if outside_training:
        lines += [
            "",
            "The target lies outside the model's training data, where its trees give the "
            "prediction of the nearest edge: " + "; ".join(outside_training) + ".",
        ]
    return "\n".join(lines) + "\n"
