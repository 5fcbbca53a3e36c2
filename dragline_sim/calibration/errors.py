"""Exceptions of the calibration model.

Both derive from :class:`dragline_sim.errors.ConfigError` (and so from ``ValueError``), so a caller
that already catches bad configuration catches these too.
"""

from __future__ import annotations

from dragline_sim.errors import ConfigError

__all__ = ["CalibrationDataError", "CalibrationModelFileError"]


class CalibrationDataError(ConfigError):
    """A dataset, a property mapping or a thesis table is missing columns or holds bad values."""


class CalibrationModelFileError(ConfigError):
    """A saved calibration model folder is missing files or cannot be read back."""
