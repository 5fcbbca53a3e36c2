"""The loop itself and its decision rule (docs/loop.md).

1. **Baseline**: the model with its declared parameters calibrated to all rows; its residuals
   and their structure; its held-out error (cross-validated, the dataset's metric). Rows are
   weighted by the noise scale the model declares (:meth:`LoopModel.noise_scale`), and scored
   by least squares or, with ``DecisionRule(loss="huber")``, fitted with Huber's loss and
   scored by squares capped at 3 robust sigmas (:mod:`.fit`).
2. **Forward selection**: at each step every remaining effect is added in turn to the effects
   chosen so far (all their parameters refitted jointly) and scored by held-out error and
   AICc. An effect is *supported* only if, against the model of the step before, (a) its
   held-out error is at least ``min_improvement`` lower, (b) its AICc at least
   ``min_aicc_drop`` lower (Burnham & Anderson: a difference of 4 or more means considerably
   less support for the worse model), and (c) its per-row held-out losses are lower by a
   one-sided Wilcoxon signed-rank test at ``alpha`` divided by the number of candidates tried
   so far, over all steps (Bonferroni: every candidate tried is a chance of a false
   discovery). The supported effect with the lowest held-out error is added; the selection
   stops when none passes.
3. **Ties**: a runner-up whose per-row held-out losses the winner's do not beat (one-sided
   Wilcoxon at ``alpha``) is *indistinguishable* from it on these data: the verdict names both
   and what measurement would separate them, instead of one cause.
4. **What is left**: the final model's residuals against every condition, the order column and
   the prediction (bias, trend, curvature; Holm-Bonferroni over the family). Each remaining
   structure is *unexplained*, reported with the held-out gain of an empirical term in that
   variable; an effect chosen while structure remains is *partial*, never the cause. Spread
   (residuals growing with a variable) is reported apart, as noise the model does not declare.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from dragline_sim.errors import ConfigError
from dragline_sim.loop import residuals as residual_analysis
from dragline_sim.loop.dataset import MIN_ROWS_FOR_EFFECTS, MeasuredDataset
from dragline_sim.loop.fit import (
    Fit,
    Loss,
    fit,
    held_out_predictions,
    normalised_scale,
    robust_sigma,
    standardised,
)
from dragline_sim.loop.model import Effects, LoopModel, as_effects
from dragline_sim.loop.scoring import Scorer, robust_loss, wilcoxon_p
from dragline_sim.loop.unexplained import remaining_structure

NONE_SUPPORTED = "none supported"
TOO_FEW_ROWS = "too few rows"
OUTLIER_SIGMAS = 3.0  # a row whose robust residual exceeds this many sigmas is listed
SUSPECT_SIGMAS = 5.0  # least squares: rows this far from the rest's spread are pointed at


@dataclass(frozen=True)
class DecisionRule:
    min_improvement: float = 0.2  # held-out error must fall by 20 % of the step before's
    min_aicc_drop: float = 4.0
    alpha: float = 0.05  # family-wise, over all candidates tried
    loss: str = "squared"  # or "huber": robust to gross outliers

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_improvement < 1.0:
            raise ConfigError(f"min_improvement must be in [0, 1), got {self.min_improvement}")
        if not 0.0 < self.alpha < 1.0:
            raise ConfigError(f"alpha must be in (0, 1), got {self.alpha}")
        if not self.min_aicc_drop >= 0.0:
            raise ConfigError(f"min_aicc_drop must be >= 0, got {self.min_aicc_drop}")
        if self.loss not in ("squared", "huber"):
            raise ConfigError(f"loss must be 'squared' or 'huber', got {self.loss!r}")

    def text(self, units: str = "per-row") -> str:
        """The rule in words; ``units``: what the Wilcoxon test pairs ("per-row", or
        "per-block" for a model held out in blocks of time)."""
        return (
            f"effects are added one at a time (forward selection); one is added only if its "
            f"held-out error is at least {self.min_improvement:.0%} below the step before's, "
            f"its AICc at least {self.min_aicc_drop:g} lower, and its {units} held-out losses "
            f"lower by a one-sided Wilcoxon signed-rank test at p < {self.alpha:g} / (number "
            "of candidates tried so far); among those, the lowest held-out error wins, and a "
            f"runner-up it does not beat (Wilcoxon p >= {self.alpha:g}) is reported as "
            "indistinguishable"
        )


@dataclass
class Candidate:
    name: str  # the effect added at this step
    effects: Effects  # every effect of the fitted model
    description: str
    fit: Fit
    held_out: np.ndarray
    held_out_error: float
    losses: np.ndarray  # per-row held-out losses
    p_value: float
    supported: bool
    reasons: list[str] = field(default_factory=list)

    def summary(self, reference_error: float) -> dict:
        improvement = 1.0 - self.held_out_error / reference_error if reference_error else 0.0
        return {
            "name": self.name,
            "effects": list(self.effects),
            "description": self.description,
            "parameters": self.fit.params,
            "held_out_error": self.held_out_error,
            "improvement": improvement,
            "aicc": self.fit.aicc,
            "wilcoxon_p": self.p_value,
            "supported": self.supported,
            "not_supported_because": self.reasons,
        }


@dataclass
class Step:
    """One round of forward selection: the model it started from, the candidates tried, the
    one added, and the swaps that then improved the model (an earlier effect replaced by one
    not chosen: greedy selection can pick a mimic first)."""

    index: int
    start: Fit
    start_error: float
    start_losses: np.ndarray
    loss: Loss
    threshold: float  # the Wilcoxon level after the Bonferroni count
    candidates: list[Candidate]
    chosen: Candidate | None
    swaps: list[tuple[str, str, Candidate]] = field(default_factory=list)  # (out, in, model)
    reported_error: float = math.nan  # the result's held-out error on the first step's loss

    @property
    def result(self) -> Candidate | None:
        """The model at the end of the step (after its swaps)."""
        return self.swaps[-1][2] if self.swaps else self.chosen


@dataclass
class LoopResult:
    dataset: MeasuredDataset
    model: LoopModel
    rule: DecisionRule
    scale: np.ndarray  # the normalised noise scale of each row
    baseline: Fit
    baseline_held_out: np.ndarray
    baseline_error: float
    steps: list[Step]
    final: Fit
    final_error: float
    structure_before: dict
    structure_after: dict
    unexplained: list[dict]
    noise_structure: list[dict]
    outliers: list[int]
    too_few_rows: bool = False
    ties: dict[str, list[Candidate]] = field(default_factory=dict)  # final effect -> mimics
    closures: list[dict] = field(default_factory=list)  # too few rows: what would close the gap
    suspects: list[int] = field(default_factory=list)  # least squares: rows far from the rest

    # --- what was chosen ------------------------------------------------------------------

    @property
    def chosen_steps(self) -> list[Step]:
        return [s for s in self.steps if s.chosen is not None]

    @property
    def chosen_effects(self) -> list[str]:
        """The final model's effects, in the order they were added (a swapped-in effect takes
        the place of the one it replaced)."""
        return list(self.final.effects)

    @property
    def chosen(self) -> Candidate | None:
        """The final model as a candidate, or None when no effect was chosen."""
        steps = self.chosen_steps
        return steps[-1].result if steps else None

    @property
    def candidates(self) -> list[Candidate]:
        """The first step's candidates: each effect alone against the baseline."""
        return self.steps[0].candidates if self.steps else []

    @property
    def indistinguishable(self) -> list[list[str]]:
        """For each final effect that a mimic could replace without a significant loss: the
        effect and its mimics."""
        return [[e, *(c.name for c in self.ties[e])] for e in self.final.effects
                if self.ties.get(e)]  # fmt: skip

    @property
    def chosen_effect(self) -> str:
        """The first effect chosen, "indistinguishable: A, B" when it tied, or "none
        supported" (or "too few rows")."""
        if self.too_few_rows:
            return TOO_FEW_ROWS
        if not self.final.effects:
            return NONE_SUPPORTED
        first = self.final.effects[0]
        if self.ties.get(first):
            return "indistinguishable: " + ", ".join([first, *(c.name for c in self.ties[first])])
        return first

    @property
    def error_after(self) -> float:
        return self.final_error

    @property
    def residual_before(self) -> np.ndarray:
        return self.dataset.observed - self.baseline.prediction

    @property
    def residual_after(self) -> np.ndarray:
        return self.dataset.observed - self.final.prediction

    def effect_status(self) -> dict[str, str]:
        """Each chosen effect: "cause" if no structure is left, else "partial"."""
        status = "partial" if self.unexplained else "cause"
        tied = {name for group in self.indistinguishable for name in group}
        return {
            name: ("indistinguishable" if name in tied else status)
            for name in self.chosen_effects
        }

    # --- words ------------------------------------------------------------------------------

    def verdict(self) -> str:
        """One paragraph saying what the loop found, for the report's first lines."""
        data, metric = self.dataset, self.dataset.metric
        unit = "%" if metric == "mean_abs_pct" else data.outcome.unit
        if self.too_few_rows:
            return (
                f"Too few rows to test any effect: {len(data)} measured value(s), and an effect "
                f"needs at least {MIN_ROWS_FOR_EFFECTS} (leave-one-out needs rows to leave "
                "out, AICc needs more rows than parameters, and the smallest one-sided Wilcoxon "
                f"p-value of n rows is 2^-n). The model's in-sample {metric} is "
                f"{data.error(self.baseline.prediction):.4g} {unit}; these data can show that "
                "residual, not what causes it."
            )
        parts = []
        steps = self.chosen_steps
        if not steps:
            parts.append(
                f"No effect supported: none of the {len(self.candidates)} candidates passed "
                f"the rule; held-out {metric} stays {self.baseline_error:.4g} {unit}."
            )
        else:
            sequence = []
            final = self.chosen
            for name in self.final.effects:
                words = f"{name} ({_parameter_text(self.model, name, final.fit.params)})"
                if self.ties.get(name):
                    words += (
                        " - indistinguishable on these data from "
                        + ", ".join(c.name for c in self.ties[name])
                        + "; "
                        + _separation_text(self.model, [name, *(c.name for c in self.ties[name])])
                    )
                sequence.append(words)
            swaps = [f"{out} replaced by {into}" for s in steps for out, into, _ in s.swaps]
            parts.append(
                "Effects chosen: " + "; ".join(sequence) + f". Held-out {metric} "
                f"{self.baseline_error:.4g} -> "
                + " -> ".join(f"{s.reported_error:.4g}" for s in steps)
                + f" {unit}"
                + (f" (after each step; {', '.join(swaps)} on the way)" if swaps else "")
                + "."
            )
        if self.unexplained:
            found = "; ".join(
                f"residual {u['statistic']} against {u['variable']} (p = {u['p']:.2g}, "
                f"Holm {u['p_holm']:.2g}; an empirical term in it would cut the held-out error "
                f"by {100 * u['empirical_gain']:.0f} %)"
                for u in self.unexplained
            )
            lead = (
                "The chosen effects are partial, not the cause: " if steps else "Unexplained: "
            )
            parts.append(
                lead + f"structure remains after the final model ({found}). The model's "
                "library lacks an effect that explains it."
            )
        elif steps and not self.indistinguishable:
            parts.append("No structure is left in the residuals (Holm-adjusted).")
        if self.noise_structure:
            parts.append(
                "The noise does not scale as declared: "
                + "; ".join(f"spread against {n['variable']} (p = {n['p']:.2g})"
                            for n in self.noise_structure)  # fmt: skip
                + "."
            )
        parts.append(self.weights_text() + ".")
        if self.suspects:
            parts.append(
                f"{len(self.suspects)} row(s) lie beyond {SUSPECT_SIGMAS:g} robust sigmas of the "
                "rest (gross outliers?); least squares let them weigh on every fit: rerun with "
                "--robust to score them apart."
            )
        if self.rule.loss == "huber":
            parts.append(
                f"Robust (Huber) loss: {len(self.outliers)} row(s) rejected as outliers"
                + (f" (rows {', '.join(str(i) for i in self.outliers)})" if self.outliers else "")
                + "."
            )
        return " ".join(parts)

    def weights_text(self) -> str:
        if np.allclose(self.scale, 1.0):
            return "Rows weighted equally (the model declares no noise scale)"
        ratio = float(self.scale.max() / self.scale.min())
        return (
            f"Rows weighted by the model's noise scale (1/s^2; s spans a factor {ratio:.3g} "
            "between the least and the most precise row)"
        )

    # --- figures ----------------------------------------------------------------------------

    def rule_text(self) -> str:
        """The decision rule in words, saying what this model's Wilcoxon test pairs."""
        blocks = getattr(self.model, "holdout", "rows") == "blocks"
        return self.rule.text("per-block (mean over each held-out block)" if blocks else "per-row")

    def figures(self) -> dict:
        chosen_names = {
            p.name for e in self.chosen_effects for p in self.model.effect(e).parameters
        }
        effect_parameters = {k: v for k, v in self.final.params.items() if k in chosen_names}
        return {
            "dataset": self.dataset.name,
            "model": self.model.name,
            "rows": len(self.dataset),
            "metric": self.dataset.metric,
            "metric_unit": "%"
            if self.dataset.metric == "mean_abs_pct"
            else self.dataset.outcome.unit,
            "validation": (
                "10 contiguous blocks of " + str(self.dataset.order)
                if getattr(self.model, "holdout", "rows") == "blocks"
                else "leave-one-out" if len(self.dataset) <= 40 else "10-fold"
            ),
            "decision_rule": asdict(self.rule) | {"text": self.rule_text()},
            "declared_parameters": {
                p.name: self.baseline.params[p.name] for p in self.model.declared
            },
            "baseline_aicc": self.baseline.aicc,
            "verdict": self.verdict(),
            "chosen_effect": self.chosen_effect,
            "chosen_effects": self.chosen_effects,
            "effect_status": self.effect_status(),
            "effect_parameters": effect_parameters,
            "steps": [self._step_figures(s) for s in self.steps],
            "indistinguishable": self.indistinguishable,
            "unexplained_structure": self.unexplained,
            "noise_structure": self.noise_structure,
            "weights": {
                "kind": "equal" if np.allclose(self.scale, 1.0) else "model noise scale",
                "text": self.weights_text(),
                "scale_min": float(self.scale.min()),
                "scale_max": float(self.scale.max()),
                "loss": self.rule.loss,
                "robust_sigma": self.steps[-1].loss.sigma
                if self.steps and self.rule.loss == "huber"
                else None,
            },
            "outliers": self.outliers,
            "closing_parameters_untested": self.closures,
            "suspected_outliers": self.suspects,
            "error_before": self.baseline_error,
            "error_after": self.error_after,
            "error_before_in_sample": self.dataset.error(self.baseline.prediction),
            "error_after_in_sample": self.dataset.error(self.final.prediction),
            "candidates": [c.summary(self.baseline_error) for c in self.candidates],
            "model_figures": self.model.extra_figures(
                self.baseline.params, self.final.params, tuple(self.chosen_effects)
            ),
            "residual_structure_before": self.structure_before,
            "residual_structure_after": self.structure_after,
        }

    def _step_figures(self, step: Step) -> dict:
        return {
            "step": step.index,
            "start_effects": list(step.start.effects),
            "start_error": step.start_error,
            "wilcoxon_threshold": step.threshold,
            "effect": step.chosen.name if step.chosen else None,
            "swaps": [{"out": out, "in": into} for out, into, _ in step.swaps],
            "effects_after": list(step.result.effects) if step.result else list(step.start.effects),
            "parameters": step.result.fit.params if step.result else {},
            "held_out_error": step.result.held_out_error if step.result else step.start_error,
            "held_out_error_on_first_loss": step.reported_error if step.result else None,
            "candidates": [c.summary(step.start_error) for c in step.candidates],
        }


def _parameter_text(model: LoopModel, effect: str, params: dict[str, float]) -> str:
    own = {p.name: p for p in model.effect(effect).parameters}
    return ", ".join(
        f"{name} = {params[name]:.4g}{'' if p.unit == '-' else ' ' + p.unit}"
        for name, p in own.items()
    )


def _separation_text(model: LoopModel, names: list[str]) -> str:
    observables = [
        f"{name} changes {model.effect(name).observable}"
        for name in names
        if model.effect(name).observable
    ]
    if not observables:
        return (
            "the outcome alone cannot separate them; a measurement each predicts differently "
            "would"
        )
    return "a measurement would separate them: " + "; ".join(observables)


# --- refinements of the greedy selection ---------------------------------------------------


def _evaluated(model, scorer, name, effects) -> Candidate:
    fitted, held, error, losses = scorer.evaluate(model, effects)
    return Candidate(name, effects, model.effect(name).description, fitted, held, error, losses,
                     math.nan, True)  # fmt: skip


def _improve_by_swaps(model, scorer, step: Step, remaining: list[str], say) -> None:
    """Replace an earlier effect of the step's model by one not chosen while that lowers both
    the held-out error and AICc (a greedy first pick can be a mimic of the true effect, which
    the second effect then shows up)."""
    while True:
        current = step.result
        best = None
        for k, out in enumerate(current.effects[:-1]):
            for into in remaining:
                effects = (*current.effects[:k], into, *current.effects[k + 1:])
                if not model.combinable(effects):
                    continue
                trial = _evaluated(model, scorer, into, effects)
                better = (trial.held_out_error < current.held_out_error
                          and trial.fit.aicc < current.fit.aicc)  # fmt: skip
                if better and (best is None or trial.held_out_error < best[2].held_out_error):
                    best = (out, into, trial)
        if best is None:
            return
        out, into, trial = best
        say(f"step {step.index}: {out} replaced by {into}: held-out {trial.held_out_error:.4g}")
        step.swaps.append(best)
        remaining.remove(into)
        remaining.append(out)


def _ties(model, scorer, final: Fit, final_losses, names, rule, say) -> dict[str, list]:
    """For each effect of the final model, the effects not chosen that could take its place
    without a significant loss (the final model's per-row held-out losses do not beat the
    swapped model's at ``alpha``, one-sided Wilcoxon), where the swapped model still beats
    the final model without that effect: on these data the two cannot be told apart."""
    ties: dict[str, list[Candidate]] = {}
    others = [n for n in names if n not in final.effects]
    for k, effect in enumerate(final.effects):
        without = final.effects[:k] + final.effects[k + 1:]
        _, _, error_without, _ = scorer.evaluate(model, without)
        ties[effect] = []
        for into in others:
            effects = (*final.effects[:k], into, *final.effects[k + 1:])
            if not model.combinable(effects):
                continue
            trial = _evaluated(model, scorer, into, effects)
            if trial.held_out_error < error_without and wilcoxon_p(
                trial.losses, final_losses
            ) >= rule.alpha:
                ties[effect].append(trial)
                say(f"{effect} and {into} are indistinguishable on these data")
    return ties


# --- the loop -------------------------------------------------------------------------------


def run_loop(
    model: LoopModel,
    data: MeasuredDataset,
    rule: DecisionRule = DecisionRule(),
    effects: list[str] | None = None,
    log=None,
) -> LoopResult:
    """The whole loop on ``data`` (see the module docstring)."""
    say = log or (lambda message: None)
    names = list(effects) if effects is not None else [e.name for e in model.effects]
    for name in names:
        model.effect(name)  # an unknown name is an error naming the model's effects
    observed = data.observed
    scale = normalised_scale(model.noise_scale(data.condition_values(), observed), len(data))
    variables = data.variables()
    predicted_name = f"predicted_{data.outcome.name}"

    def with_prediction(prediction):
        out = dict(variables)
        if np.ptp(observed) > 0:  # else residual = constant - prediction: a slope of -1
            out[predicted_name] = prediction
        return out

    if len(data) < MIN_ROWS_FOR_EFFECTS:
        baseline = fit(model, data, (), scale=scale)
        held = held_out_predictions(model, data, (), scale=scale)
        error = data.error(held) if np.all(np.isfinite(held)) else math.nan
        structure = residual_analysis.structure(observed - baseline.prediction, variables,
                                                rule.alpha)  # fmt: skip
        say(f"{len(data)} row(s): too few to test any effect")
        closures = []
        for name in names:  # what each effect would need to close the gap: not a test
            if model.combinable((name,)):
                closing = fit(model, data, (name,), scale=scale)
                own = model.effect(name).parameters
                at_bound = [p.name for p in own if p.lower < p.upper and min(
                    abs(closing.params[p.name] - p.lower), abs(closing.params[p.name] - p.upper)
                ) <= 1e-6 * (p.upper - p.lower)]  # fmt: skip
                closures.append({"effect": name,
                                 "parameters": {p.name: closing.params[p.name] for p in own},
                                 "at_bound": at_bound,
                                 "error_in_sample": data.error(closing.prediction)})  # fmt: skip
        return LoopResult(data, model, rule, scale, baseline, held, error, [], baseline, error,
                          structure, structure, [], [], [], too_few_rows=True,
                          closures=closures)  # fmt: skip

    current: Effects = ()
    loss = robust_loss(model, data, scale, names, rule)
    scorer = first_scorer = Scorer(data, scale, loss)
    start, start_held, start_error, start_losses = scorer.evaluate(model, current)
    baseline, baseline_held, baseline_error = start, start_held, start_error
    say(f"baseline: held-out {data.metric} {baseline_error:.4g}, AICc {baseline.aicc:.2f}")
    steps: list[Step] = []
    tried = 0
    remaining = list(names)
    while remaining:
        combos = [(name, (*current, name)) for name in remaining]
        combos = [(name, combo) for name, combo in combos if model.combinable(combo)]
        if not combos:
            break
        tried += len(combos)
        threshold = rule.alpha / tried
        candidates = []
        for name, combo in combos:
            fitted, held, error, losses = scorer.evaluate(model, combo)
            p = wilcoxon_p(start_losses, losses)
            reasons = []
            if not error <= (1.0 - rule.min_improvement) * start_error:
                reasons.append(
                    f"held-out error {error:.4g} not {rule.min_improvement:.0%} below "
                    f"{start_error:.4g}"
                )
            if not fitted.aicc <= start.aicc - rule.min_aicc_drop:
                reasons.append(
                    f"AICc {fitted.aicc:.2f} not {rule.min_aicc_drop:g} below {start.aicc:.2f}"
                )
            if not p < threshold:
                reasons.append(f"Wilcoxon p = {p:.3g} not below {threshold:.3g}")
            candidates.append(Candidate(name, combo, model.effect(name).description, fitted,
                                        held, error, losses, p, not reasons, reasons))  # fmt: skip
            say(
                f"step {len(steps) + 1}: {' + '.join(combo)}: held-out {error:.4g}, AICc "
                f"{fitted.aicc:.2f}, p = {p:.3g} -> "
                f"{'supported' if not reasons else 'not supported'}"
            )
        supported = [c for c in candidates if c.supported]
        chosen = min(supported, key=lambda c: c.held_out_error) if supported else None
        step = Step(len(steps) + 1, start, start_error, start_losses, loss, threshold,
                    candidates, chosen)  # fmt: skip
        steps.append(step)
        if chosen is None:
            break
        remaining.remove(chosen.name)
        if len(chosen.effects) > 1:
            _improve_by_swaps(model, scorer, step, remaining, say)
        current = step.result.effects
        # the step's result was scored with the loop's one loss already: no refit
        result = step.result
        start, start_held = result.fit, result.held_out
        start_error, start_losses = result.held_out_error, result.losses
    final = start
    # every step is scored with the one loss of the loop (_robust_loss), so the errors before
    # and after compare directly
    for step in steps:
        if step.result is not None:
            step.reported_error = first_scorer.error(step.result.held_out)
    final_error = first_scorer.error(start_held)
    structure_before = residual_analysis.structure(
        (observed - baseline.prediction) / scale, with_prediction(baseline.prediction), rule.alpha
    )
    structure_after, unexplained, noise = remaining_structure(
        model, data, scorer, final, final_error, rule, with_prediction(final.prediction),
        predicted_name,
    )
    ties = _ties(model, scorer, final, start_losses, names, rule, say)
    outliers: list[int] = []
    suspects: list[int] = []
    z = standardised(final.prediction, observed, scale)
    if rule.loss == "huber":
        far = np.abs(z - np.median(z)) > OUTLIER_SIGMAS * loss.sigma
        outliers = [int(i) for i in np.flatnonzero(far)]
    else:  # least squares: rows far out of the rest's spread are only pointed at
        far = np.abs(z - np.median(z)) > SUSPECT_SIGMAS * robust_sigma(z)
        suspects = [int(i) for i in np.flatnonzero(far)]
    return LoopResult(data, model, rule, scale, baseline, baseline_held, baseline_error, steps,
                      final, final_error, structure_before, structure_after, unexplained, noise,
                      outliers, ties=ties, suspects=suspects)  # fmt: skip


__all__ = [
    "MIN_ROWS_FOR_EFFECTS",
    "NONE_SUPPORTED",
    "TOO_FEW_ROWS",
    "Candidate",
    "DecisionRule",
    "LoopResult",
    "Step",
    "as_effects",
    "run_loop",
]
