"""The bag package's exceptions.

:class:`BagError` is raised at the entry points of :mod:`dragline_perception.bags` for a bag
that cannot be read (missing, not a rosbag2, truncated or corrupt) or written; reader errors of
rosbags and mcap are translated into it at the boundary. :class:`FrameError` marks one bad
frame (unknown encoding, wrong data size, NaN tilt): replay skips it and counts its ``code``.
:class:`ReplayInterrupted` is the :class:`BagError` of a replay stopped by SIGINT or SIGTERM.
"""

from __future__ import annotations

from typing import Any

from dragline_perception.errors import PerceptionError

__all__ = ["BagError", "FrameError", "ReplayInterrupted"]


class BagError(PerceptionError):
    """A bag that cannot be read or written, with where reading stopped.

    Attributes:
        messages_read: messages read before the failure (0 when the bag did not open).
        last_stamp_ns: log time of the last message read, nanoseconds, or None.
        summary: what was done before the failure (a replay's ``ReplaySummary``), or None.
    """

    def __init__(
        self,
        message: str,
        *,
        messages_read: int = 0,
        last_stamp_ns: int | None = None,
        summary: Any = None,
    ) -> None:
        super().__init__(message)
        self.messages_read = messages_read
        self.last_stamp_ns = last_stamp_ns
        self.summary = summary


class FrameError(PerceptionError, ValueError):
    """One message that cannot become a frame; ``code`` is the reason counted in summaries,
    e.g. ``"unknown_encoding"``, ``"size_mismatch"``, ``"undecodable_image"``, ``"nan_tilt"``."""

    def __init__(self, message: str, code: str) -> None:
        super().__init__(message)
        self.code = code


class ReplayInterrupted(BagError):
    """A replay stopped by a signal (``signal_name``: ``"SIGINT"`` or ``"SIGTERM"``, and
    ``signal_number``), after closing its output with every pair processed before it."""

    def __init__(self, message: str, *, signal_name: str, signal_number: int, **where: Any) -> None:
        super().__init__(message, **where)
        self.signal_name = signal_name
        self.signal_number = signal_number
