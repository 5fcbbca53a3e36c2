"""Model-free refinement in the simulator: a secant (Broyden) iteration on the micro-parameters.

The calibration model answers "which micro-parameters give these properties" from its training
data, and near the answer it is no better than the data around it. The refinement of the round
trip (:mod:`dragline_sim.calibration.roundtrip`) therefore solves ``simulate(x) = target``
directly, for x = (E*, mu, k*, mu_r), by Newton steps on an approximate Jacobian:

- the first Jacobian is a linear least-squares fit to the dataset's points whose properties lie
  nearest the target (the triaxial points already run, not the model);
- after every new triaxial point it is corrected by Broyden's rank-one update
  ``J <- J + (dr - J dx) dx^T / (dx^T dx)`` (Broyden 1965; Nocedal & Wright, *Numerical
  Optimization*, 2nd ed., section 11.1), so that it reproduces the step just taken.

Residuals are three: ``ln(E_ym / E_ym*)``, ``(nu - nu*) / 0.1`` and ``ln(mu_f / mu_f*)``. Table
3.4's fourth property, E_sm, is a function of E_ym and nu (eq. 3.27), so it is met when they
are. With four parameters for three residuals the step is the least-norm solution (the
pseudo-inverse) in unit coordinates (each parameter mapped onto [0, 1] over :data:`BOUNDS`, on a
log scale for E* and mu), shortened to a trust radius and kept inside the bounds; a parameter
already at a bound that the step would push past is held there and the step is solved on the
others (:func:`bounded_step`).

Everything here is a small pure function on arrays; :func:`roundtrip.round_trip` runs the loop.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from dragline_sim.calibration.errors import CalibrationDataError

__all__ = [
    "BOUNDS",
    "PARAMETERS",
    "bounded_step",
    "broyden_update",
    "from_unit",
    "local_jacobian",
    "residual",
    "secant_step",
    "to_unit",
]

PARAMETERS = ("effective_modulus", "friction", "stiffness_ratio", "rolling_friction")
# where the refinement may go: (scale, low, high) per micro-parameter, SI. Wider than the
# stage-one cube (generate.STAGE_ONE): a formation may need a k* or mu_r the dataset lacks.
BOUNDS = {
    "effective_modulus": ("log", 1e7, 1e12),
    "friction": ("log", 0.05, 100.0),
    "stiffness_ratio": ("linear", 0.1, 10.0),
    "rolling_friction": ("linear", 0.0, 3.0),
}
NU_UNIT = 0.1  # Poisson's ratio residual per unit: 0.1 of nu weighs like a factor e in a modulus
DEFAULT_NEIGHBOURS = 16
DEFAULT_TRUST_RADIUS = 0.15  # in unit coordinates: a factor 5.6 in E*, 1.5 in k*, 0.45 in mu_r


def to_unit(parameters: Mapping[str, float]) -> np.ndarray:
    """Micro-parameters (SI) -> unit coordinates, (4,). A missing k* is 1 and mu_r 0 (the
    thesis's fixed values)."""
    values = {"stiffness_ratio": 1.0, "rolling_friction": 0.0, **parameters}
    out = np.empty(len(PARAMETERS))
    for i, name in enumerate(PARAMETERS):
        scale, low, high = BOUNDS[name]
        value = float(values[name])
        if scale == "log":
            if not value > 0:
                raise CalibrationDataError(f"{name} must be > 0 for a log coordinate, got {value}")
            out[i] = (math.log(value) - math.log(low)) / (math.log(high) - math.log(low))
        else:
            out[i] = (value - low) / (high - low)
    return out


def from_unit(unit: np.ndarray) -> dict[str, float]:
    """Unit coordinates -> micro-parameters (SI), clipped to :data:`BOUNDS`."""
    unit = np.clip(np.asarray(unit, float), 0.0, 1.0)
    out = {}
    for u, name in zip(unit, PARAMETERS, strict=True):
        scale, low, high = BOUNDS[name]
        if scale == "log":
            out[name] = float(math.exp(math.log(low) + u * (math.log(high) - math.log(low))))
        else:
            out[name] = float(low + u * (high - low))
    return out


def residual(simulated: Mapping[str, float], target: Mapping[str, float]) -> np.ndarray:
    """(3,): ln(E_ym ratio), Poisson's ratio difference / NU_UNIT, ln(mu_f ratio)."""
    for name in ("youngs_modulus", "friction_coefficient"):
        if not simulated[name] > 0:
            raise CalibrationDataError(f"the triaxial test gave {name} = {simulated[name]}")
    return np.array(
        [
            math.log(simulated["youngs_modulus"] / target["youngs_modulus"]),
            (simulated["poisson_ratio"] - target["poisson_ratio"]) / NU_UNIT,
            math.log(simulated["friction_coefficient"] / target["friction_coefficient"]),
        ]
    )


def local_jacobian(
    samples: Sequence[tuple[Mapping[str, float], Mapping[str, float]]],
    target: Mapping[str, float],
    neighbours: int = DEFAULT_NEIGHBOURS,
    ridge: float = 1e-3,
) -> np.ndarray:
    """(3, 4) d residual / d unit coordinates: a linear fit to the ``neighbours`` samples
    (micro-parameters, properties) whose residuals are smallest.

    A small ridge keeps the fit defined when the neighbours barely vary in some parameter.
    """
    usable = [
        (p, s) for p, s in samples
        if s["youngs_modulus"] > 0 and s["friction_coefficient"] > 0
        and math.isfinite(s["poisson_ratio"])
    ]  # fmt: skip
    need = len(PARAMETERS) + 1
    if len(usable) < need:
        raise CalibrationDataError(
            f"a local Jacobian needs at least {need} finished triaxial points, got {len(usable)}"
        )
    units = np.array([to_unit(p) for p, _ in usable])
    residuals = np.array([residual(s, target) for _, s in usable])
    nearest = np.argsort(np.linalg.norm(residuals, axis=1))[: max(need, neighbours)]
    x = units[nearest] - units[nearest].mean(axis=0)
    y = residuals[nearest] - residuals[nearest].mean(axis=0)
    coefficients = np.linalg.solve(x.T @ x + ridge * np.eye(x.shape[1]), x.T @ y)  # (4, 3)
    return coefficients.T


def secant_step(
    jacobian: np.ndarray, r: np.ndarray, trust_radius: float = DEFAULT_TRUST_RADIUS
) -> np.ndarray:
    """The least-norm Newton step ``-J^+ r`` in unit coordinates, no longer than the radius."""
    if not trust_radius > 0:
        raise CalibrationDataError(f"trust radius must be > 0, got {trust_radius}")
    step = -np.linalg.pinv(jacobian) @ r
    length = float(np.linalg.norm(step))
    return step * (trust_radius / length) if length > trust_radius else step


def bounded_step(
    jacobian: np.ndarray,
    r: np.ndarray,
    unit: np.ndarray,
    trust_radius: float = DEFAULT_TRUST_RADIUS,
) -> np.ndarray:
    """:func:`secant_step` from ``unit`` with the parameters at a bound that the step would
    push further out held fixed (and the step solved again on the others), so that a
    saturated parameter does not use up the trust radius."""
    unit = np.asarray(unit, float)
    free = np.ones(unit.shape[0], bool)
    while free.any():
        step = np.zeros(unit.shape[0])
        step[free] = secant_step(jacobian[:, free], r, trust_radius)
        blocked = free & (((unit <= 0.0) & (step < 0.0)) | ((unit >= 1.0) & (step > 0.0)))
        if not blocked.any():
            return step
        free &= ~blocked
    return np.zeros(unit.shape[0])


def broyden_update(jacobian: np.ndarray, step: np.ndarray, change: np.ndarray) -> np.ndarray:
    """Broyden's rank-one correction: the new Jacobian maps ``step`` onto ``change`` exactly
    and agrees with the old one on every direction orthogonal to ``step``."""
    length2 = float(step @ step)
    if length2 == 0.0:
        return jacobian
    return jacobian + np.outer(change - jacobian @ step, step) / length2
