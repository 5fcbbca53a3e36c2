"""How the loop scores a model on held-out rows: per-row losses, the dataset's metric on them,
the one loss of a loop run (squared, or robust), and the paired Wilcoxon test between two
models' per-row losses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from dragline_sim.loop.dataset import MeasuredDataset
from dragline_sim.loop.fit import (
    SQUARED,
    Loss,
    fit,
    held_out_predictions,
    holdout_groups,
    robust_sigma,
    standardised,
)
from dragline_sim.loop.model import Effects, LoopModel

__all__ = ["Scorer", "robust_loss", "wilcoxon_p"]



def wilcoxon_p(reference: np.ndarray, candidate: np.ndarray) -> float:
    """One-sided: the candidate's per-row losses are lower than the reference's."""
    diff = reference - candidate  # > 0 where the candidate is better
    diff = diff[np.isfinite(diff) & (diff != 0)]
    if len(diff) < 3:
        return 1.0
    return float(stats.wilcoxon(diff, alternative="greater").pvalue)


@dataclass(frozen=True)
class Scorer:
    """Held-out predictions turned into per-row losses and the dataset's metric."""

    data: MeasuredDataset
    scale: np.ndarray
    loss: Loss

    def losses(self, prediction: np.ndarray) -> np.ndarray:
        return self.loss.per_row(standardised(prediction, self.data.observed, self.scale))

    def error(self, prediction: np.ndarray) -> float:
        """The metric on the standardised residuals under the loss (the plain metric when
        rows are weighted alike and the loss is squared)."""
        if np.allclose(self.scale, 1.0) and self.loss.kind == "squared":
            return self.data.error(prediction)
        q = self.losses(prediction)
        if self.data.metric == "rmse":
            return float(np.sqrt(np.mean(q)))
        return float(100.0 * np.mean(np.sqrt(q)) / np.mean(np.abs(self.data.observed)))

    def evaluate(self, model: LoopModel, effects: Effects):
        """(in-sample fit, held-out predictions, held-out error, held-out losses): per row, or,
        for a model held out in blocks of time (:func:`~dragline_sim.loop.fit.holdout_groups`),
        the mean of each block's rows, so that the Wilcoxon test compares independent units."""
        fitted = fit(model, self.data, effects, scale=self.scale, loss=self.loss)
        held = held_out_predictions(model, self.data, effects, scale=self.scale, loss=self.loss,
                                    start=fitted.params)  # fmt: skip
        losses = self.losses(held)
        groups = holdout_groups(model, self.data)
        if groups is not None:
            losses = np.array([np.mean(losses[groups == g]) for g in np.unique(groups)])
        return fitted, held, self.error(held), losses


def robust_loss(model, data, scale, names, rule) -> Loss:
    """The loss of the whole loop: squared, or (``rule.loss == "huber"``) Huber's at a robust
    scale of the noise, estimated once: sigma0 from the baseline's residuals (1.4826 MAD about
    their median), then a Huber fit at sigma0 of the richest model the library allows (every
    effect together, where ``combinable`` and the rows allow it) and the MAD of its residuals,
    the smaller of the two kept (an effect the baseline lacks inflates sigma0, a poorly
    determined rich model sigma1). Every step is scored on this one scale."""
    if rule.loss == "squared":
        return SQUARED
    baseline = fit(model, data, (), scale=scale)
    sigma0 = robust_sigma(standardised(baseline.prediction, data.observed, scale))
    richest: Effects = tuple(names)
    if not model.combinable(richest) or len(model.free_parameters(richest)) + 2 > len(data):
        return Loss("huber", sigma0)
    rich = fit(model, data, richest, scale=scale, loss=Loss("huber", sigma0))
    sigma1 = robust_sigma(standardised(rich.prediction, data.observed, scale))
    return Loss("huber", min(sigma0, sigma1))
