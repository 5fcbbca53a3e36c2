"""The one exception of the evaluation package."""

from __future__ import annotations

from dragline_perception.errors import PerceptionError

__all__ = ["EvaluationError"]


class EvaluationError(PerceptionError, ValueError):
    """Inputs the metrics cannot score: mismatched lists, bad shapes, unknown labels or phases."""
