"""What a model offers the loop: declared parameters (calibrated before any effect is tried),
a library of candidate effects, each with its own parameters, and how its noise scales.

Adding an effect to a model is one :class:`Effect` in its ``effects`` and the branch of its
``predict`` that applies the effect's parameters (docs/loop.md). The loop may ask for several
effects at once (forward selection): ``predict`` receives every chosen effect's parameters in
``params`` and the tuple of their names in ``effects``, and applies them all.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from dragline_sim.errors import ConfigError

Effects = tuple[str, ...]


def as_effects(effects: str | Iterable[str] | None) -> Effects:
    """``None`` -> ``()``, ``"a"`` -> ``("a",)``, an iterable of names -> a tuple of them."""
    if effects is None:
        return ()
    if isinstance(effects, str):
        return (effects,)
    return tuple(effects)


def need_setting(config: dict, key: str, model: str):
    """``config[key]``, or a ConfigError naming the missing ``[model]`` setting."""
    if key not in config:
        raise ConfigError(f"model {model} needs {key!r} in the dataset's [model] table")
    return config[key]


def need_columns(conditions: dict, names: tuple[str, ...], model: str) -> None:
    """A ConfigError naming the condition columns a model reads and the dataset lacks."""
    missing = [n for n in names if n not in conditions]
    if missing:
        raise ConfigError(f"model {model} reads condition column(s) {missing}; declare them")


@dataclass(frozen=True)
class Parameter:
    """A fitted parameter: its start, bounds and unit."""

    name: str
    initial: float
    lower: float
    upper: float
    unit: str = "-"
    description: str = ""

    def __post_init__(self) -> None:
        if not (self.lower <= self.initial <= self.upper) or not all(
            math.isfinite(v) for v in (self.lower, self.initial, self.upper)
        ):
            raise ConfigError(
                f"parameter {self.name}: need finite lower <= initial <= upper, got "
                f"{self.lower}, {self.initial}, {self.upper}"
            )


@dataclass(frozen=True)
class Effect:
    """A candidate effect the model can be extended by.

    ``observable``: what else the effect changes that the outcome alone may not show (e.g.
    "the lateral position of every object"), so that when two effects fit the data equally
    well the report can say which measurement would separate them.
    """

    name: str
    description: str
    parameters: tuple[Parameter, ...]
    observable: str = ""


class LoopModel(ABC):
    """A model the loop can fit: ``predict`` the outcome for a table of conditions, with the
    declared parameters and the parameters of the effects named in ``effects``."""

    name: str = ""
    description: str = ""
    declared: tuple[Parameter, ...] = ()
    effects: tuple[Effect, ...] = ()
    #: "rows": each row is held out alone (independent measurements); "blocks": a time series,
    #: held out in contiguous blocks of the dataset's order column (loop.fit.holdout_groups)
    holdout: str = "rows"

    def effect(self, name: str) -> Effect:
        for e in self.effects:
            if e.name == name:
                return e
        raise ConfigError(
            f"model {self.name} has no effect {name!r}; it has {[e.name for e in self.effects]}"
        )

    def free_parameters(self, effects: str | Iterable[str] | None) -> tuple[Parameter, ...]:
        """The declared parameters and those of every effect named (each parameter once)."""
        out = list(self.declared)
        seen = {p.name for p in out}
        for name in as_effects(effects):
            for p in self.effect(name).parameters:
                if p.name not in seen:
                    out.append(p)
                    seen.add(p.name)
        return tuple(out)

    def combinable(self, effects: Effects) -> bool:
        """Whether ``predict`` can apply these effects together (default: any set)."""
        return True

    def noise_scale(self, conditions: dict[str, np.ndarray], observed: np.ndarray):
        """The relative standard deviation of each row's measurement noise, (n,) > 0, or
        ``None`` for the same noise on every row (the default). Fits are weighted by its
        inverse square, and held-out errors and AICc use the same weights."""
        return None

    def extra_figures(self, params_before: dict, params_after: dict, effects: Effects) -> dict:
        """Figures a model adds to the report in its own field's terms (default: none)."""
        return {}

    @abstractmethod
    def predict(
        self, conditions: dict[str, np.ndarray], params: dict[str, float], effects: Effects
    ) -> np.ndarray:
        """Predicted outcome (n,) for the conditions (each (n,)) with the declared parameters
        and the named effects' parameters in ``params``; NaN where the model cannot predict
        (e.g. rays that do not meet)."""
