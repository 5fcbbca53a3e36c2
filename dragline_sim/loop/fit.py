"""Fits, held-out predictions, per-row losses and the information criterion.

A fit is a bounded least-squares fit (scipy ``least_squares``, trust-region reflective) of the
free parameters (the model's declared ones and those of every effect named) to the rows given,
from the parameters' initial values and from two more starts inside the bounds; the best is
kept. Held-out predictions come from refitting with each fold left out: leave-one-out for up
to ``LOO_MAX_ROWS`` rows, else ten folds; for a model of a time series (``LoopModel.holdout =
"blocks"``, rows ordered by the dataset's ``order`` column) ten contiguous blocks of that
order, so that a held-out row's neighbours in time, whose errors are correlated with its own,
are held out with it (:func:`holdout_groups`).

**Weights.** When a model declares how its noise scales (``LoopModel.noise_scale``: the
relative standard deviation ``s_i`` of each row), residuals are standardised, ``z_i = r_i /
s_i`` with ``s`` normalised so that ``mean(1 / s^2) = 1`` (``z`` stays in the outcome's unit).
Fits minimise ``sum z^2``; held-out errors and AICc use the same ``z``.

**Robust loss.** With ``Loss(kind="huber")`` the fit minimises Huber's loss of ``z`` with the
threshold ``c = 1.345 sigma`` (95 % efficiency under Gaussian noise), ``sigma`` a robust scale
of the noise (1.4826 x a median absolute deviation) fixed by the caller, so every model is
scored with one loss. Rows are scored (held-out errors, AICc, the Wilcoxon test) by the squared
residual capped at ``(3 sigma)^2``: a gross outlier then weighs the same in every model, where
under Huber's linear tail a few of them would outweigh everything the other rows show.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from dragline_sim.errors import ConfigError
from dragline_sim.loop.dataset import MeasuredDataset
from dragline_sim.loop.model import Effects, LoopModel, as_effects

LOO_MAX_ROWS = 40
FOLDS = 10
INVALID_RESIDUAL = 1e6  # residual (in outcome units) of a row the model cannot predict
HUBER_EFFICIENCY = 1.345  # Huber's threshold in units of sigma: 95 % efficiency at the Gaussian
SCORE_CAP_SIGMAS = 3.0  # robust scoring: squared residuals capped at (3 sigma)^2
MAD_TO_SIGMA = 1.4826  # sigma = 1.4826 x median absolute deviation, for Gaussian noise


@dataclass(frozen=True)
class Loss:
    """How residuals are scored: ``"squared"`` (least squares) or ``"huber"`` with the robust
    scale ``sigma`` of the standardised residuals (outcome units)."""

    kind: str = "squared"
    sigma: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in ("squared", "huber"):
            raise ConfigError(f"loss must be 'squared' or 'huber', got {self.kind!r}")
        if not (self.sigma > 0 and math.isfinite(self.sigma)):
            raise ConfigError(f"the loss's scale must be positive, got {self.sigma}")

    @property
    def threshold(self) -> float:
        return HUBER_EFFICIENCY * self.sigma

    def per_row(self, z: np.ndarray) -> np.ndarray:
        """Each row's score, in outcome units squared: z^2, capped at (3 sigma)^2 when
        robust."""
        z = np.abs(np.asarray(z, float))
        if self.kind == "squared":
            return z * z
        return np.minimum(z * z, (SCORE_CAP_SIGMAS * self.sigma) ** 2)


SQUARED = Loss()


def robust_sigma(z: np.ndarray) -> float:
    """1.4826 x the median absolute deviation of ``z`` about its median (a floor of 1e-12)."""
    z = np.asarray(z, float)
    z = z[np.isfinite(z)]
    if len(z) == 0:
        return 1.0
    return max(MAD_TO_SIGMA * float(np.median(np.abs(z - np.median(z)))), 1e-12)


def normalised_scale(scale: np.ndarray | None, n: int) -> np.ndarray:
    """The noise scale ``s`` (n,), normalised to ``mean(1/s^2) = 1`` (ones for no scale)."""
    if scale is None:
        return np.ones(n)
    s = np.asarray(scale, float)
    if s.shape != (n,) or not np.all(np.isfinite(s) & (s > 0)):
        raise ConfigError("a model's noise scale must be positive and finite on every row")
    return s * math.sqrt(float(np.mean(1.0 / s**2)))


@dataclass(frozen=True)
class Fit:
    effects: Effects
    params: dict[str, float]
    prediction: np.ndarray  # (n,) on the rows fitted
    loss_total: float  # sum of the per-row losses of the standardised residuals
    n: int
    k: int

    @property
    def effect(self) -> str | None:
        """The last effect added (None for the baseline)."""
        return self.effects[-1] if self.effects else None

    @property
    def aicc(self) -> float:
        """Akaike's criterion with the small-sample correction (Hurvich & Tsai 1989), for
        Gaussian errors of the declared relative scale: n ln(L/n) + 2k + 2k(k+1)/(n-k-1),
        with L the summed loss (the weighted RSS for least squares)."""
        n, k = self.n, self.k
        if n - k - 1 <= 0:
            return math.inf
        return (
            n * math.log(max(self.loss_total, 1e-300) / n) + 2 * k + 2 * k * (k + 1) / (n - k - 1)
        )


def _predict(model, conditions, names, x, effects, fixed):
    params = dict(fixed)
    params.update(zip(names, (float(v) for v in x), strict=True))
    return np.asarray(model.predict(conditions, params, effects), float)


def standardised(prediction: np.ndarray, observed: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(prediction - observed) / scale, with a large value where the model cannot predict."""
    r = (np.asarray(prediction, float) - observed) / scale
    return np.where(np.isfinite(r), r, INVALID_RESIDUAL)


def fit(
    model: LoopModel,
    data: MeasuredDataset,
    effects=None,
    fixed=None,
    *,
    scale: np.ndarray | None = None,
    loss: Loss = SQUARED,
    start: dict[str, float] | None = None,
) -> Fit:
    """Fit the model's free parameters (declared + the effects') to ``data``.

    ``scale``: the normalised noise scale of ``data``'s rows (:func:`normalised_scale`);
    ``None`` weighs every row alike. ``start``: one starting point (e.g. the fit to all rows,
    for a fold that leaves a few out) instead of the three default starts.
    """
    effects = as_effects(effects)
    fixed = dict(fixed or {})
    free = [p for p in model.free_parameters(effects) if p.name not in fixed]
    names = [p.name for p in free]
    conditions = data.condition_values()
    observed = data.observed
    s = np.ones(len(observed)) if scale is None else np.asarray(scale, float)
    if not free:
        prediction = _predict(model, conditions, [], [], effects, fixed)
        z = standardised(prediction, observed, s)
        return Fit(effects, fixed, prediction, float(loss.per_row(z).sum()), len(observed), 0)

    def residuals(x):
        return standardised(_predict(model, conditions, names, x, effects, fixed), observed, s)

    lower = np.array([p.lower for p in free])
    upper = np.array([p.upper for p in free])
    span = upper - lower
    if start is not None:
        starts = [np.array([start.get(p.name, p.initial) for p in free])]
    else:
        starts = [np.array([p.initial for p in free]), lower + 0.25 * span, lower + 0.75 * span]
    flat = lower == upper
    lower_, upper_ = lower.copy(), upper.copy()
    upper_[flat] = lower_[flat] + 1e-12  # a pinned parameter: least_squares needs lower < upper
    # a robust fit starts from each start directly at its threshold: a least-squares fit first
    # would be pulled by the outliers (to a bound, seen), and Huber's nearly-L1 loss does not
    # climb back from there
    kwargs = {"loss": "huber", "f_scale": loss.threshold} if loss.kind == "huber" else {}
    best, best_total = None, math.inf
    for x0 in starts:
        x0 = np.clip(x0, lower_, upper_)
        result = least_squares(
            residuals, x0, bounds=(lower_, upper_), x_scale=np.maximum(span, 1e-12), **kwargs
        )
        total = float(loss.per_row(result.fun).sum())
        if total < best_total:
            best, best_total = result, total
    params = dict(fixed)
    params.update(zip(names, (float(v) for v in best.x), strict=True))
    prediction = _predict(model, conditions, names, best.x, effects, fixed)
    return Fit(effects, params, prediction, best_total, len(observed), len(free))


def contiguous_blocks(order: np.ndarray, count: int = FOLDS) -> np.ndarray:
    """Block number (n,) of each row: the rows sorted by ``order`` (stable) cut into ``count``
    contiguous runs of nearly equal length (as many as rows, if fewer)."""
    order = np.asarray(order, dtype=float)
    blocks = np.empty(len(order), dtype=int)
    ranked = np.argsort(order, kind="stable")
    for number, part in enumerate(np.array_split(ranked, min(count, len(order)))):
        blocks[part] = number
    return blocks


def holdout_groups(model: LoopModel, data: MeasuredDataset) -> np.ndarray | None:
    """The blocks a time-series model's rows are held out in (``model.holdout == "blocks"``),
    by the dataset's ``order`` column; ``None`` for models whose rows are held out alone."""
    if getattr(model, "holdout", "rows") != "blocks":
        return None
    if data.order is None:
        raise ConfigError(
            f"model {model.name} holds out contiguous blocks of time: dataset {data.name} must "
            "name its time column in [dataset] order"
        )
    return contiguous_blocks(data.table[data.order])


def folds(n: int, seed: int = 0, groups: np.ndarray | None = None) -> list[np.ndarray]:
    """Held-out index sets: one per group when ``groups`` (n,) is given; else one row each
    (leave-one-out) up to LOO_MAX_ROWS, else ten folds of a fixed shuffle."""
    if groups is not None:
        return [np.flatnonzero(groups == g) for g in np.unique(groups)]
    if n <= LOO_MAX_ROWS:
        return [np.array([i]) for i in range(n)]
    order = np.random.default_rng(seed).permutation(n)
    return [np.sort(part) for part in np.array_split(order, FOLDS)]


def held_out_predictions(
    model: LoopModel,
    data: MeasuredDataset,
    effects=None,
    *,
    scale: np.ndarray | None = None,
    loss: Loss = SQUARED,
    start: dict[str, float] | None = None,
) -> np.ndarray:
    """Prediction (n,) of every row by a fit to the other rows (NaN with a single row).

    ``start``: where each fold's fit starts (the fit to all rows: a fold differs from it by a
    few rows, so one start near the optimum replaces the three-start search)."""
    effects = as_effects(effects)
    n = len(data)
    prediction = np.full(n, np.nan)
    if n < 2:
        return prediction
    s = np.ones(n) if scale is None else np.asarray(scale, float)
    everything = np.arange(n)
    for test in folds(n, groups=holdout_groups(model, data)):
        train = np.setdiff1d(everything, test)
        trained = fit(model, data.subset(train), effects, scale=s[train], loss=loss, start=start)
        prediction[test] = _predict(
            model, data.subset(test).condition_values(), [], [], effects, trained.params
        )
    return prediction
