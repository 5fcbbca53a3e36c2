"""A processing thread that keeps only the newest job, with a rate limit.

The node's subscriptions must never wait for the detector. They :meth:`~LatestOnlyWorker.submit`
a job (a synchronised pair, or one camera's frame) and return; one worker thread runs the jobs
one at a time. While it is busy, or waiting for the rate limit, a newer job replaces the one
waiting, and the replaced job is counted as dropped (``dropped_busy`` or
``dropped_rate_limit``): the output is never more than one job behind the input.

Rate limit: jobs start at most ``max_rate_hz`` on average, metered by a token bucket that holds
``burst`` jobs, so arrival jitter around the limit does not drop jobs; ``max_rate_hz = 0``
means no limit. Times come from ``time.monotonic`` (seconds).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Generic, TypeVar

__all__ = ["LatestOnlyWorker"]

T = TypeVar("T")


class LatestOnlyWorker(Generic[T]):
    """Runs ``process(job)`` in one thread for the newest submitted job.

    Args:
        process: called in the worker thread with each job that is not replaced.
        max_rate_hz: average start rate limit, jobs per second (0 = none).
        burst: jobs the rate limit lets through back to back (>= 1).
        on_error: called with the exception when ``process`` raises; the worker goes on.
        name: the thread's name.
    """

    def __init__(
        self,
        process: Callable[[T], None],
        max_rate_hz: float = 0.0,
        burst: int = 2,
        on_error: Callable[[BaseException], None] | None = None,
        name: str = "detector-worker",
    ) -> None:
        if burst < 1:
            raise ValueError(f"burst must be >= 1, got {burst}")
        self._process = process
        self._on_error = on_error
        self._name = name
        self._burst = float(burst)
        self._cond = threading.Condition()
        self._pending: T | None = None
        self._has_pending = False
        self._busy = False
        self._stopping = False
        self._thread: threading.Thread | None = None
        self._tokens = self._burst
        self._refilled_at = time.monotonic()
        self.max_rate_hz = max_rate_hz
        self.submitted = 0
        self.processed = 0
        self.errors = 0
        self.dropped_busy = 0
        self.dropped_rate_limit = 0

    @property
    def max_rate_hz(self) -> float:
        """The rate limit, jobs per second (0 = none); may be changed while running."""
        return self._max_rate_hz

    @max_rate_hz.setter
    def max_rate_hz(self, value: float) -> None:
        if not value >= 0.0:
            raise ValueError(f"max_rate_hz must be >= 0, got {value}")
        with self._cond:
            self._max_rate_hz = float(value)
            self._cond.notify_all()

    @property
    def dropped(self) -> int:
        """Jobs replaced before they started, for any reason."""
        return self.dropped_busy + self.dropped_rate_limit

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Start the thread (no-op when running)."""
        if self.running:
            return
        with self._cond:
            self._stopping = False
            self._tokens, self._refilled_at = self._burst, time.monotonic()
        self._thread = threading.Thread(target=self._loop, name=self._name, daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> bool:
        """Discard the waiting job, let the running one finish, join. True when joined."""
        with self._cond:
            self._stopping = True
            self._pending, self._has_pending = None, False
            self._cond.notify_all()
        thread, self._thread = self._thread, None
        if thread is None:
            return True
        thread.join(timeout_s)
        return not thread.is_alive()

    def submit(self, job: T) -> bool:
        """Queue ``job`` as the next one; False when it replaced a waiting job (counted)."""
        with self._cond:
            self.submitted += 1
            replaced = self._has_pending
            if replaced:  # waiting while the worker runs a job: busy; else the rate limit
                if self._busy or self._max_rate_hz <= 0.0:
                    self.dropped_busy += 1
                else:
                    self.dropped_rate_limit += 1
            self._pending, self._has_pending = job, True
            self._cond.notify_all()
        return not replaced

    def idle(self) -> bool:
        """Nothing waiting and nothing running."""
        with self._cond:
            return not self._has_pending and not self._busy

    def _seconds_until_token(self) -> float:
        """Refill the bucket; 0 when a job may start now, else seconds to wait."""
        if self._max_rate_hz <= 0.0:
            return 0.0
        now = time.monotonic()
        elapsed = now - self._refilled_at
        self._tokens = min(self._burst, self._tokens + elapsed * self._max_rate_hz)
        self._refilled_at = now
        if self._tokens >= 1.0:
            return 0.0
        return (1.0 - self._tokens) / self._max_rate_hz

    def _next_job(self) -> tuple[bool, T | None]:
        with self._cond:
            while not self._stopping:
                if not self._has_pending:
                    self._cond.wait()
                    continue
                wait_s = self._seconds_until_token()
                if wait_s <= 0.0:
                    break
                self._cond.wait(wait_s)
            if self._stopping:
                return False, None
            if self._max_rate_hz > 0.0:
                self._tokens -= 1.0
            job, self._pending, self._has_pending = self._pending, None, False
            self._busy = True
            return True, job

    def _loop(self) -> None:
        while True:
            ok, job = self._next_job()
            if not ok:
                return
            try:
                self._process(job)  # type: ignore[arg-type]
            except Exception as err:  # the worker must outlive one bad job
                self.errors += 1
                if self._on_error is not None:
                    self._on_error(err)
            finally:
                with self._cond:
                    self._busy = False
                    self.processed += 1
