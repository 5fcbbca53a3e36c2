"""The perception side's exceptions: one base class, one subclass per kind of bad input."""

from __future__ import annotations

__all__ = ["ConfigError", "ModelFileError", "PerceptionError"]


class PerceptionError(Exception):
    """Base of every error raised on purpose by ``dragline_perception``."""


class ConfigError(PerceptionError, ValueError):
    """A configuration value that is missing, of the wrong type or out of range."""


class ModelFileError(PerceptionError):
    """A model checkpoint that cannot be read or does not fit the configuration."""
