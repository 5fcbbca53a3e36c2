"""Pairing the left and right camera streams by time stamp, and the latest tilt readings.

message_filters is not available here, so this is a small, deterministic stand-in for its
ApproximateTime policy, matching it only loosely. Stamps are integer nanoseconds (ROS
``builtin_interfaces/Time`` as ``sec * 10**9 + nanosec``); the slop is given in seconds.

Rule of :class:`ApproximateTimeSync`:

* each stream keeps a queue of unpaired items sorted by stamp (arrival order does not matter);
* an item whose stamp is not newer than the last item already paired on its stream is late:
  it is dropped at once (counted);
* when an item arrives, its best partner is the item of the other queue with the closest stamp
  (ties: the older); if they are within the slop (``|dt| <= slop``) the pair is emitted at
  once, without waiting for a possibly closer partner (latency over optimality);
* on a pair, every item of either queue older than its member of the pair is dropped
  (counted): by construction no queued item had a partner within the slop, so nothing that
  could still pair in order is lost;
* a queue longer than ``queue_size`` drops its oldest item (counted), so a stream whose partner
  goes silent holds at most ``queue_size`` items.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from dragline_perception.ranging.errors import RangingError

__all__ = ["ApproximateTimeSync", "LatestValue", "SyncedPair"]

L = TypeVar("L")
R = TypeVar("R")
T = TypeVar("T")

_NS_PER_S = 1_000_000_000


def _seconds_to_ns(name: str, seconds: float) -> int:
    if not (math.isfinite(seconds) and seconds >= 0.0):
        raise RangingError(f"{name} = {seconds!r} s must be finite and >= 0", "bad_parameter")
    return round(seconds * _NS_PER_S)


@dataclass(frozen=True)
class SyncedPair(Generic[L, R]):
    """A left and a right item whose stamps (nanoseconds) are within the slop."""

    left_stamp_ns: int
    left: L
    right_stamp_ns: int
    right: R

    @property
    def skew_ns(self) -> int:
        """``right_stamp_ns - left_stamp_ns``, nanoseconds."""
        return self.right_stamp_ns - self.left_stamp_ns


class _Queue(Generic[T]):
    """Unpaired items of one stream sorted by stamp, with the last paired stamp."""

    def __init__(self) -> None:
        self.stamps: list[int] = []
        self.items: list[T] = []
        self.last_paired_ns: int | None = None
        self.dropped = 0

    def insert(self, stamp_ns: int, item: T) -> None:
        index = bisect.bisect_right(self.stamps, stamp_ns)
        self.stamps.insert(index, stamp_ns)
        self.items.insert(index, item)

    def closest(self, stamp_ns: int) -> int | None:
        """Index of the closest stamp (the older on a tie), or None when empty."""
        if not self.stamps:
            return None
        index = bisect.bisect_left(self.stamps, stamp_ns)
        candidates = [k for k in (index - 1, index) if 0 <= k < len(self.stamps)]
        return min(candidates, key=lambda k: (abs(self.stamps[k] - stamp_ns), self.stamps[k]))

    def pop(self, index: int) -> tuple[int, T]:
        return self.stamps.pop(index), self.items.pop(index)

    def drop_older_than(self, stamp_ns: int) -> None:
        count = bisect.bisect_left(self.stamps, stamp_ns)
        del self.stamps[:count], self.items[:count]
        self.dropped += count

    def trim(self, queue_size: int) -> None:
        excess = len(self.stamps) - queue_size
        if excess > 0:
            del self.stamps[:excess], self.items[:excess]
            self.dropped += excess


class ApproximateTimeSync(Generic[L, R]):
    """Pairs two stamped streams within ``slop_s`` (see the module docstring for the rule).

    Args:
        slop_s: largest stamp difference of a pair, seconds (rounded to whole nanoseconds).
        queue_size: unpaired items kept per stream (>= 1).
    """

    def __init__(self, slop_s: float, queue_size: int = 10) -> None:
        if queue_size < 1:
            raise RangingError(f"queue_size = {queue_size!r} must be >= 1", "bad_parameter")
        self.slop_ns = _seconds_to_ns("slop_s", slop_s)
        self.queue_size = int(queue_size)
        self._left: _Queue[L] = _Queue()
        self._right: _Queue[R] = _Queue()
        self.pairs = 0

    @property
    def dropped_left(self) -> int:
        """Left items dropped unpaired (late, older than a pair, or over the queue size)."""
        return self._left.dropped

    @property
    def dropped_right(self) -> int:
        """Right items dropped unpaired."""
        return self._right.dropped

    @property
    def pending_left(self) -> int:
        """Left items waiting for a partner."""
        return len(self._left.stamps)

    @property
    def pending_right(self) -> int:
        """Right items waiting for a partner."""
        return len(self._right.stamps)

    def add_left(self, stamp_ns: int, item: L) -> SyncedPair[L, R] | None:
        """Offer a left item (stamp in nanoseconds); returns the pair it completes, if any."""
        match = self._add(self._left, self._right, int(stamp_ns), item)
        if match is None:
            return None
        (left_stamp, left), (right_stamp, right) = match
        return SyncedPair(left_stamp, left, right_stamp, right)

    def add_right(self, stamp_ns: int, item: R) -> SyncedPair[L, R] | None:
        """Offer a right item (stamp in nanoseconds); returns the pair it completes, if any."""
        match = self._add(self._right, self._left, int(stamp_ns), item)
        if match is None:
            return None
        (right_stamp, right), (left_stamp, left) = match
        return SyncedPair(left_stamp, left, right_stamp, right)

    def _add(
        self, own: _Queue[Any], other: _Queue[Any], stamp_ns: int, item: Any
    ) -> tuple[tuple[int, Any], tuple[int, Any]] | None:
        if own.last_paired_ns is not None and stamp_ns <= own.last_paired_ns:
            own.dropped += 1
            return None
        partner = other.closest(stamp_ns)
        if partner is None or abs(other.stamps[partner] - stamp_ns) > self.slop_ns:
            own.insert(stamp_ns, item)
            own.trim(self.queue_size)
            return None
        partner_stamp, partner_item = other.pop(partner)
        own.drop_older_than(stamp_ns)
        other.drop_older_than(partner_stamp)
        own.last_paired_ns = stamp_ns
        other.last_paired_ns = partner_stamp
        self.pairs += 1
        return (stamp_ns, item), (partner_stamp, partner_item)


class LatestValue(Generic[T]):
    """The newest reading of a sensor (e.g. one camera's tilt angle) with its stamp.

    :meth:`get` returns it only while ``|at_ns - stamp| <= max_age``, else None (stale, or
    nothing received yet); a reading slightly newer than ``at_ns`` counts as fresh.
    """

    def __init__(self, max_age_s: float) -> None:
        self.max_age_ns = _seconds_to_ns("max_age_s", max_age_s)
        self._stamp_ns: int | None = None
        self._value: T | None = None

    @property
    def stamp_ns(self) -> int | None:
        """Stamp of the held reading, nanoseconds; None before the first."""
        return self._stamp_ns

    def update(self, stamp_ns: int, value: T) -> bool:
        """Keep ``value`` unless the held reading is newer; True when kept."""
        stamp_ns = int(stamp_ns)
        if self._stamp_ns is not None and stamp_ns < self._stamp_ns:
            return False
        self._stamp_ns, self._value = stamp_ns, value
        return True

    def get(self, at_ns: int) -> T | None:
        """The reading if it is within ``max_age`` of ``at_ns`` (nanoseconds), else None."""
        if self._stamp_ns is None or abs(int(at_ns) - self._stamp_ns) > self.max_age_ns:
            return None
        return self._value
