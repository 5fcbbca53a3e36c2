"""The loop itself and its decision rule.

1. The baseline: the model with its declared parameters calibrated to all rows; its residuals
   and their structure; its held-out error (cross-validated, the dataset's metric).
2. Each candidate effect: fitted the same way, scored by held-out error and AICc.
3. The decision rule (:class:`DecisionRule`): an effect is *supported* only if, against the
   baseline, (a) its held-out error is at least ``min_improvement`` lower, (b) its AICc is at
   least ``min_aicc_drop`` lower (Burnham & Anderson: a difference of 4 or more means
   considerably less support for the worse model), and (c) its per-row held-out squared
   errors are lower than the baseline's by a one-sided Wilcoxon signed-rank test at
   ``alpha`` divided by the number of candidates (Bonferroni, since every candidate tried is
   a chance of a false discovery). Among supported effects the lowest held-out error wins;
   with none, the verdict is "none supported".
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

from dragline_sim.errors import ConfigError
from dragline_sim.loop import residuals as residual_analysis
from dragline_sim.loop.dataset import MeasuredDataset
from dragline_sim.loop.fit import Fit, fit, held_out_predictions
from dragline_sim.loop.model import LoopModel

NONE_SUPPORTED = "none supported"


@dataclass(frozen=True)
class DecisionRule:
    min_improvement: float = 0.2  # held-out error must fall by 20 % of the baseline's
    min_aicc_drop: float = 4.0
    alpha: float = 0.05  # family-wise, over all candidates

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_improvement < 1.0:
            raise ConfigError(f"min_improvement must be in [0, 1), got {self.min_improvement}")
        if not 0.0 < self.alpha < 1.0:
            raise ConfigError(f"alpha must be in (0, 1), got {self.alpha}")
        if not self.min_aicc_drop >= 0.0:
            raise ConfigError(f"min_aicc_drop must be >= 0, got {self.min_aicc_drop}")

    def text(self) -> str:
        return (
            f"an effect is chosen only if its held-out error is at least "
            f"{self.min_improvement:.0%} below the baseline's, its AICc at least "
            f"{self.min_aicc_drop:g} lower, and its per-row held-out squared errors lower by a "
            f"one-sided Wilcoxon signed-rank test at p < {self.alpha:g} / (number of "
            "candidates); among those, the lowest held-out error wins"
        )


@dataclass
class Candidate:
    name: str
    description: str
    fit: Fit
    held_out: np.ndarray
    held_out_error: float
    p_value: float
    supported: bool
    reasons: list[str] = field(default_factory=list)

    def summary(self, baseline_error: float) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "parameters": self.fit.params,
            "held_out_error": self.held_out_error,
            "improvement": 1.0 - self.held_out_error / baseline_error if baseline_error else 0.0,
            "aicc": self.fit.aicc,
            "wilcoxon_p": self.p_value,
            "supported": self.supported,
            "not_supported_because": self.reasons,
        }


@dataclass
class LoopResult:
    dataset: MeasuredDataset
    model: LoopModel
    rule: DecisionRule
    baseline: Fit
    baseline_held_out: np.ndarray
    baseline_error: float
    candidates: list[Candidate]
    chosen: Candidate | None
    structure_before: dict
    structure_after: dict

    @property
    def chosen_effect(self) -> str:
        return self.chosen.name if self.chosen else NONE_SUPPORTED

    @property
    def error_after(self) -> float:
        return self.chosen.held_out_error if self.chosen else self.baseline_error

    @property
    def residual_before(self) -> np.ndarray:
        return self.dataset.observed - self.baseline.prediction

    @property
    def residual_after(self) -> np.ndarray:
        chosen = self.chosen.fit if self.chosen else self.baseline
        return self.dataset.observed - chosen.prediction

    def figures(self) -> dict:
        effect_parameters = {}
        if self.chosen:
            names = {p.name for p in self.model.effect(self.chosen.name).parameters}
            effect_parameters = {k: v for k, v in self.chosen.fit.params.items() if k in names}
        return {
            "dataset": self.dataset.name,
            "model": self.model.name,
            "rows": len(self.dataset),
            "metric": self.dataset.metric,
            "metric_unit": "%"
            if self.dataset.metric == "mean_abs_pct"
            else self.dataset.outcome.unit,
            "validation": "leave-one-out" if len(self.dataset) <= 40 else "10-fold",
            "decision_rule": asdict(self.rule) | {"text": self.rule.text()},
            "declared_parameters": {
                p.name: self.baseline.params[p.name] for p in self.model.declared
            },
            "baseline_aicc": self.baseline.aicc,
            "chosen_effect": self.chosen_effect,
            "effect_parameters": effect_parameters,
            "error_before": self.baseline_error,
            "error_after": self.error_after,
            "error_before_in_sample": self.dataset.error(self.baseline.prediction),
            "error_after_in_sample": self.dataset.error(
                (self.chosen.fit if self.chosen else self.baseline).prediction
            ),
            "candidates": [c.summary(self.baseline_error) for c in self.candidates],
            "model_figures": self.model.extra_figures(
                self.baseline.params,
                (self.chosen.fit if self.chosen else self.baseline).params,
                self.chosen.name if self.chosen else None,
            ),
            "residual_structure_before": self.structure_before,
            "residual_structure_after": self.structure_after,
        }


def _wilcoxon_p(baseline_sq: np.ndarray, candidate_sq: np.ndarray) -> float:
    diff = baseline_sq - candidate_sq  # > 0 where the candidate is better
    diff = diff[np.isfinite(diff) & (diff != 0)]
    if len(diff) < 3:
        return 1.0
    return float(stats.wilcoxon(diff, alternative="greater").pvalue)


def run_loop(
    model: LoopModel,
    data: MeasuredDataset,
    rule: DecisionRule = DecisionRule(),
    effects: list[str] | None = None,
    log=None,
) -> LoopResult:
    """The whole loop on ``data`` (see the module docstring)."""
    say = log or (lambda message: None)
    variables = data.variables()
    baseline = fit(model, data, None)
    baseline_held_out = held_out_predictions(model, data, None)
    baseline_error = data.error(baseline_held_out)
    say(f"baseline: held-out {data.metric} {baseline_error:.4g}, AICc {baseline.aicc:.2f}")
    observed = data.observed
    baseline_sq = (baseline_held_out - observed) ** 2
    names = effects if effects is not None else [e.name for e in model.effects]
    threshold = rule.alpha / max(len(names), 1)
    candidates = []
    for name in names:
        effect = model.effect(name)
        fitted = fit(model, data, name)
        held_out = held_out_predictions(model, data, name)
        error = data.error(held_out)
        p = _wilcoxon_p(baseline_sq, (held_out - observed) ** 2)
        reasons = []
        if not error <= (1.0 - rule.min_improvement) * baseline_error:
            reasons.append(
                f"held-out error {error:.4g} not {rule.min_improvement:.0%} below "
                f"{baseline_error:.4g}"
            )
        if not fitted.aicc <= baseline.aicc - rule.min_aicc_drop:
            reasons.append(
                f"AICc {fitted.aicc:.2f} not {rule.min_aicc_drop:g} below {baseline.aicc:.2f}"
            )
        if not p < threshold:
            reasons.append(f"Wilcoxon p = {p:.3g} not below {threshold:.3g}")
        candidate = Candidate(
            name, effect.description, fitted, held_out, error, p, not reasons, reasons
        )
        candidates.append(candidate)
        say(
            f"{name}: held-out {error:.4g}, AICc {fitted.aicc:.2f}, p = {p:.3g}"
            f" -> {'supported' if not reasons else 'not supported'}"
        )
    supported = [c for c in candidates if c.supported]
    chosen = min(supported, key=lambda c: c.held_out_error) if supported else None
    # residuals against the model's own output too, unless the observations are one value
    # (then residual = constant - prediction, a slope of -1 by construction)
    predicted = f"predicted_{data.outcome.name}"
    after_fit = chosen.fit if chosen else baseline
    before_vars, after_vars = dict(variables), dict(variables)
    if np.ptp(observed) > 0:
        before_vars[predicted] = baseline.prediction
        after_vars[predicted] = after_fit.prediction
    structure_before = residual_analysis.structure(observed - baseline.prediction, before_vars)
    structure_after = residual_analysis.structure(observed - after_fit.prediction, after_vars)
    return LoopResult(
        data, model, rule, baseline, baseline_held_out, baseline_error, candidates, chosen,
        structure_before, structure_after,
    )  # fmt: skip
