"""The node's worker thread (latest-only, rate limit), warnings and health bookkeeping."""

from __future__ import annotations

import threading
import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from dragline_perception.node.health import (
    CameraInput,
    LatencyWindow,
    PipelineSnapshot,
    RateLimitedWarner,
    camera_status,
    pipeline_status,
)
from dragline_perception.node.worker import LatestOnlyWorker

WAIT_S = 5.0
S = 1_000_000_000


def _wait(done, timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if done():
            return True
        time.sleep(0.005)
    return False


def test_busy_worker_keeps_only_the_newest_job_and_counts_the_rest():
    release = threading.Event()
    started = threading.Event()
    done: list[int] = []

    def process(job: int) -> None:
        started.set()
        if job == 0:
            release.wait(WAIT_S)
        done.append(job)

    worker = LatestOnlyWorker(process)
    worker.start()
    try:
        assert worker.submit(0)
        assert started.wait(WAIT_S)
        assert worker.submit(1)  # waits: nothing replaced yet
        assert not worker.submit(2)  # replaces 1
        assert not worker.submit(3)  # replaces 2
        release.set()
        assert _wait(worker.idle)
    finally:
        assert worker.stop()
    assert done == [0, 3]
    assert (worker.dropped_busy, worker.dropped_rate_limit, worker.dropped) == (2, 0, 2)
    assert worker.processed == 2 and worker.submitted == 4


def test_rate_limit_spaces_jobs_and_counts_rate_limited_drops():
    starts: list[float] = []
    worker = LatestOnlyWorker(
        lambda job: starts.append(time.monotonic()), max_rate_hz=20.0, burst=1
    )
    worker.start()
    try:
        for k in range(3):
            worker.submit(k)
            assert _wait(worker.idle)
        # Three jobs at 20 Hz: at least 50 ms apart.
        assert all(b - a >= 0.045 for a, b in zip(starts, starts[1:], strict=False))
        worker.submit(10)
        worker.submit(11)  # while the first waits for a token: a rate-limit drop
        assert _wait(worker.idle)
    finally:
        worker.stop()
    assert worker.dropped_rate_limit == 1 and worker.dropped_busy == 0
    assert len(starts) == 4


def test_jobs_at_the_rate_limit_are_not_dropped():
    worker = LatestOnlyWorker(lambda job: None, max_rate_hz=50.0)  # burst 2 absorbs jitter
    worker.start()
    try:
        for k in range(10):
            worker.submit(k)
            time.sleep(0.02 + (0.004 if k % 2 else -0.004))  # 50 Hz with +-4 ms jitter
        assert _wait(worker.idle)
    finally:
        worker.stop()
    assert worker.dropped == 0 and worker.processed == 10


def test_a_failing_job_is_reported_and_the_worker_goes_on():
    errors: list[BaseException] = []
    done: list[int] = []

    def process(job: int) -> None:
        if job == 0:
            raise RuntimeError("bad frame")
        done.append(job)

    worker = LatestOnlyWorker(process, on_error=errors.append)
    worker.start()
    try:
        worker.submit(0)
        assert _wait(worker.idle)
        worker.submit(1)
        assert _wait(lambda: done == [1])
    finally:
        worker.stop()
    assert worker.errors == 1 and str(errors[0]) == "bad frame"


def test_rate_limited_warner_logs_once_per_period_and_counts_all():
    now = [0]
    logged: list[str] = []
    warner = RateLimitedWarner(logged.append, period_s=5.0, clock_ns=lambda: now[0])
    assert warner.warn("size_mismatch", "left image: too short")
    now[0] = 1 * S
    assert not warner.warn("size_mismatch", "left image: too short")
    assert warner.warn("nan_tilt", "right tilt is nan")  # another key: its own period
    now[0] = 6 * S
    assert warner.warn("size_mismatch", "left image: too short")
    assert warner.counts == {"size_mismatch": 3, "nan_tilt": 1}
    assert len(logged) == 3
    assert "size_mismatch: 2 since the last warning, 3 in all" in logged[-1]


def test_latency_window_percentiles():
    window = LatencyWindow(size=100)
    assert all(v != v for v in window.percentiles(50, 99))  # NaN when empty
    for value in range(1, 201):  # only the last 100 (101..200) are kept
        window.add(float(value))
    p50, p99 = window.percentiles(50, 99)
    assert len(window) == 100
    assert p50 == pytest.approx(150.5) and p99 == pytest.approx(199.01)


def test_camera_status_warns_after_the_timeout():
    camera = CameraInput("right", "/camera/right/image_raw", started_ns=0)
    status = camera_status("detector", camera, int(0.5 * S), timeout_s=1.0)
    assert status.level == DiagnosticStatus.OK and "waiting" in status.message
    camera.record_frame(1 * S)
    status = camera_status("detector", camera, int(2.5 * S), timeout_s=1.0)
    assert status.level == DiagnosticStatus.WARN and status.message == "no image for 1.5 s"
    assert status.name == "detector: right camera"


def test_pipeline_status_levels():
    def level(**kwargs) -> tuple[int, str]:
        status = pipeline_status("detector", PipelineSnapshot(**kwargs))
        return status.level, status.message

    assert level(lifecycle="active", mode="stereo") == (DiagnosticStatus.OK, "ranging both cameras")
    code, message = level(lifecycle="active", mode="left only")
    assert code == DiagnosticStatus.WARN and message.startswith("right camera silent")
    assert level(lifecycle="inactive", mode="stereo")[0] == DiagnosticStatus.WARN
    code, message = level(lifecycle="inactive", mode="stereo", activation_error="no file")
    assert code == DiagnosticStatus.ERROR and "no file" in message
    values = {
        kv.key: kv.value
        for kv in pipeline_status(
            "detector",
            PipelineSnapshot(
                "active", "stereo", dropped_busy=2, dropped_rate_limit=3, bad_frames={"nan_tilt": 4}
            ),
        ).values
    }
    assert values["dropped_pairs"] == "5" and values["bad_frames.nan_tilt"] == "4"
    assert values["bad_frames"] == "4"
