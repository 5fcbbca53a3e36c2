"""Exceptions of the simulation domain.

Every error raised on purpose by ``dragline_sim`` derives from :class:`DraglineSimError`, so a
caller can catch the whole domain with one ``except``. Messages say what went wrong and what to do
about it. Foreign errors (``OSError``, ``ValueError`` from parsing) are translated at the boundary
with ``raise ... from err``.
"""

from __future__ import annotations

__all__ = [
    "CheckpointError",
    "ConfigError",
    "DraglineSimError",
    "MeshError",
    "PackingFileError",
    "SimulationBlowUpError",
]


class DraglineSimError(Exception):
    """Base class of all errors raised by the dragline simulation."""


class ConfigError(DraglineSimError, ValueError):
    """A configuration, scenario or argument value is invalid (also a ``ValueError``)."""


class PackingFileError(DraglineSimError):
    """A particle or packing file (CSV, LAMMPS dump/data) is malformed or inconsistent."""


class MeshError(DraglineSimError):
    """A surface mesh is broken (bad face indices, degenerate or non-finite vertices)."""


class CheckpointError(DraglineSimError):
    """A checkpoint cannot be written, or a stored one cannot be read back."""


class SimulationBlowUpError(DraglineSimError):
    """The integration went unstable: a NaN/inf value or a runaway particle velocity.

    The raiser's ``message`` says what to change (time step, stiffness, initial overlaps);
    ``str()`` appends where it happened.

    Attributes:
        message: the raiser's explanation and advice.
        step: integration step index at which the blow-up was detected.
        time_s: simulated time at that step, s.
        particle_index: index of the first offending particle, or ``None`` when unknown.
    """

    def __init__(
        self,
        message: str,
        step: int,
        time_s: float,
        particle_index: int | None = None,
    ) -> None:
        # All constructor arguments go to ``args`` so the exception pickles (dask workers).
        super().__init__(message, step, time_s, particle_index)
        self.message = message
        self.step = step
        self.time_s = time_s
        self.particle_index = particle_index

    def __str__(self) -> str:
        where = f"step {self.step}, t = {self.time_s:.6g} s"
        if self.particle_index is not None:
            where += f", particle {self.particle_index}"
        return f"{self.message} [{where}]"
