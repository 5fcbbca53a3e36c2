"""What a model offers the loop: declared parameters (calibrated before any effect is tried)
and a library of candidate effects, each with its own parameters."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from dragline_sim.errors import ConfigError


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
    """A candidate effect the model can be extended by."""

    name: str
    description: str
    parameters: tuple[Parameter, ...]


class LoopModel(ABC):
    """A model the loop can fit: ``predict`` the outcome for a table of conditions, with the
    declared parameters and (optionally) one effect's parameters in ``params``."""

    name: str = ""
    description: str = ""
    declared: tuple[Parameter, ...] = ()
    effects: tuple[Effect, ...] = ()

    def effect(self, name: str) -> Effect:
        for e in self.effects:
            if e.name == name:
                return e
        raise ConfigError(
            f"model {self.name} has no effect {name!r}; it has {[e.name for e in self.effects]}"
        )

    def free_parameters(self, effect: str | None) -> tuple[Parameter, ...]:
        extra = self.effect(effect).parameters if effect else ()
        return (*self.declared, *extra)

    def extra_figures(self, params_before: dict, params_after: dict, effect: str | None) -> dict:
        """Figures a model adds to the report in its own field's terms (default: none)."""
        return {}

    @abstractmethod
    def predict(
        self, conditions: dict[str, np.ndarray], params: dict[str, float], effect: str | None
    ) -> np.ndarray:
        """Predicted outcome (n,) for the conditions (each (n,)); NaN where the model cannot
        predict (e.g. rays that do not meet)."""
