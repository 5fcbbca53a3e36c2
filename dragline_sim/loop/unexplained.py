"""What the final model leaves unexplained: its residuals' structure (Holm-corrected) and,
for each bias, trend or curvature left, the held-out gain of an empirical term in that variable
(a constant, a line or a parabola added to the final model and cross-validated): how much a
missing effect of that shape would be worth. Spread is returned apart, as noise."""

from __future__ import annotations

import numpy as np

from dragline_sim.loop import residuals as residual_analysis
from dragline_sim.loop.model import Effect, LoopModel, Parameter
from dragline_sim.loop.scoring import Scorer

__all__ = ["EmpiricalTerm", "empirical_gain", "remaining_structure"]



class EmpiricalTerm(LoopModel):
    """The final model plus a polynomial in one variable (degree 0: an offset; 1: a line; 2:
    a parabola): what closing a residual structure without a physical effect would gain."""

    def __init__(self, inner: LoopModel, variable: str, degree: int, values: np.ndarray,
                 residual_span: float, predicted: bool) -> None:  # fmt: skip
        self.inner = inner
        self.name = inner.name
        self.description = inner.description
        self.declared = inner.declared
        self.variable, self.degree, self.predicted = variable, degree, predicted
        self.centre = float(np.mean(values))
        self.width = float(np.ptp(values)) or 1.0
        bound = 10.0 * max(residual_span, 1e-12)
        term = Effect(
            "empirical",
            f"an empirical polynomial of degree {degree} in {variable}",
            tuple(Parameter(f"empirical_c{k}", 0.0, -bound, bound) for k in range(degree + 1)),
        )
        self.effects = (*inner.effects, term)

    def combinable(self, effects):
        return self.inner.combinable(tuple(e for e in effects if e != "empirical"))

    def predict(self, conditions, params, effects):
        own = tuple(e for e in effects if e != "empirical")
        base = np.asarray(self.inner.predict(conditions, params, own), float)
        if "empirical" not in effects:
            return base
        x = base if self.predicted else np.asarray(conditions[self.variable], float)
        t = (x - self.centre) / self.width
        return base + sum(params[f"empirical_c{k}"] * t**k for k in range(self.degree + 1))


def empirical_gain(model, data, scorer, final, final_error, variable, statistic, values,
                    predicted) -> float:  # fmt: skip
    """1 - (held-out error with an empirical term in ``variable``) / (without it)."""
    from dataclasses import replace

    from dragline_sim.loop.dataset import Column

    degree = {"bias": 0, "trend": 1, "curvature": 2}[statistic]
    span = float(np.ptp(data.observed - final.prediction)) or 1.0
    wrapped = EmpiricalTerm(model, variable, degree, values, span, predicted)
    if not predicted and variable not in data.condition_values():  # the order column
        column = Column(variable, data.unit_of(variable))
        data = replace(data, conditions=(*data.conditions, column))
    _, _, error, _ = Scorer(data, scorer.scale, scorer.loss).evaluate(
        wrapped, (*final.effects, "empirical")
    )
    return 1.0 - error / final_error if final_error > 0 else 0.0


def remaining_structure(model, data, scorer, final, final_error, rule, variables, predicted_name):
    """(unexplained, noise) structure of the final model's standardised residuals."""
    z = (data.observed - final.prediction) / scorer.scale
    summary = residual_analysis.structure(z, variables, rule.alpha)
    unexplained, noise = [], []
    if summary["bias_p_holm"] < rule.alpha:
        unexplained.append({"variable": "all rows", "statistic": "bias", "p": summary["bias_p"],
                            "p_holm": summary["bias_p_holm"], "_values": None})  # fmt: skip
    for name, entry in summary["variables"].items():
        for flag in entry["flags"]:
            item = {"variable": name, "statistic": flag, "p": entry[f"{flag}_p"],
                    "p_holm": entry[f"{flag}_p_holm"], "_values": variables[name]}  # fmt: skip
            (noise if flag == "spread" else unexplained).append(item)
    for item in unexplained:
        values = item.pop("_values")
        if item["statistic"] == "bias":  # an offset: degree 0, whatever the variable
            variable, values, predicted = predicted_name, final.prediction, True
        else:
            variable, predicted = item["variable"], item["variable"] == predicted_name
        item["empirical_gain"] = empirical_gain(
            model, data, scorer, final, final_error, variable, item["statistic"], values,
            predicted,
        )
    for item in noise:
        item.pop("_values")
        item["empirical_gain"] = None
    return summary, unexplained, noise
