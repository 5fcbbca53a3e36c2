"""Fits, held-out predictions and the information criterion.

A fit is a bounded least-squares fit (scipy ``least_squares``, trust-region reflective) of the
free parameters (the model's declared ones and the effect's) to the rows given, from the
parameters' initial values and from two more starts inside the bounds; the best is kept.
Held-out predictions come from refitting with each fold left out: leave-one-out for up to
``LOO_MAX_ROWS`` rows, else ten folds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from dragline_sim.loop.dataset import MeasuredDataset
from dragline_sim.loop.model import LoopModel

LOO_MAX_ROWS = 40
FOLDS = 10
INVALID_RESIDUAL = 1e6  # residual (in outcome units) of a row the model cannot predict


@dataclass(frozen=True)
class Fit:
    effect: str | None
    params: dict[str, float]
    prediction: np.ndarray  # (n,) on the rows fitted
    rss: float
    n: int
    k: int

    @property
    def aicc(self) -> float:
        """Akaike's criterion with the small-sample correction (Hurvich & Tsai 1989), for
        Gaussian errors: n ln(RSS/n) + 2k + 2k(k+1)/(n-k-1)."""
        n, k = self.n, self.k
        if n - k - 1 <= 0:
            return math.inf
        return n * math.log(max(self.rss, 1e-300) / n) + 2 * k + 2 * k * (k + 1) / (n - k - 1)


def _predict(model, conditions, names, x, effect, fixed):
    params = dict(fixed)
    params.update(zip(names, (float(v) for v in x), strict=True))
    return np.asarray(model.predict(conditions, params, effect), float)


def fit(model: LoopModel, data: MeasuredDataset, effect: str | None = None, fixed=None) -> Fit:
    """Fit the model's free parameters (declared + the effect's) to ``data``."""
    fixed = dict(fixed or {})
    free = [p for p in model.free_parameters(effect) if p.name not in fixed]
    names = [p.name for p in free]
    conditions = data.condition_values()
    observed = data.observed
    if not free:
        prediction = _predict(model, conditions, [], [], effect, fixed)
        residual = np.where(np.isfinite(prediction), prediction - observed, INVALID_RESIDUAL)
        return Fit(effect, fixed, prediction, float(residual @ residual), len(observed), 0)

    def residuals(x):
        r = _predict(model, conditions, names, x, effect, fixed) - observed
        return np.where(np.isfinite(r), r, INVALID_RESIDUAL)

    lower = np.array([p.lower for p in free])
    upper = np.array([p.upper for p in free])
    span = upper - lower
    starts = [np.array([p.initial for p in free]), lower + 0.25 * span, lower + 0.75 * span]
    best = None
    for x0 in starts:
        x0 = np.clip(x0, lower, upper)
        flat = lower == upper
        if np.any(flat):  # a pinned parameter: least_squares needs lower < upper
            lower_, upper_ = lower.copy(), upper.copy()
            upper_[flat] = lower_[flat] + 1e-12
        else:
            lower_, upper_ = lower, upper
        result = least_squares(
            residuals, x0, bounds=(lower_, upper_), x_scale=np.maximum(span, 1e-12)
        )
        if best is None or result.cost < best.cost:
            best = result
    params = dict(fixed)
    params.update(zip(names, (float(v) for v in best.x), strict=True))
    prediction = _predict(model, conditions, names, best.x, effect, fixed)
    return Fit(effect, params, prediction, float(2.0 * best.cost), len(observed), len(free))


def folds(n: int, seed: int = 0) -> list[np.ndarray]:
    """Held-out index sets: one row each (leave-one-out) up to LOO_MAX_ROWS, else ten folds of
    a fixed shuffle."""
    if n <= LOO_MAX_ROWS:
        return [np.array([i]) for i in range(n)]
    order = np.random.default_rng(seed).permutation(n)
    return [np.sort(part) for part in np.array_split(order, FOLDS)]


def held_out_predictions(model: LoopModel, data: MeasuredDataset, effect: str | None = None):
    """Prediction (n,) of every row by a fit to the other rows."""
    n = len(data)
    prediction = np.full(n, np.nan)
    everything = np.arange(n)
    for test in folds(n):
        train = np.setdiff1d(everything, test)
        trained = fit(model, data.subset(train), effect)
        prediction[test] = _predict(
            model, data.subset(test).condition_values(), [], [], effect, trained.params
        )
    return prediction
