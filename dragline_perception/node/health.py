"""What the node knows about its own health, and the ``diagnostic_msgs`` it reports.

ROS-message-free bookkeeping (:class:`CameraInput`, :class:`LatencyWindow`,
:class:`RateLimitedWarner`) plus two builders of ``diagnostic_msgs/DiagnosticStatus``: one per
camera (:func:`camera_status`) and one for the pipeline (:func:`pipeline_status`). Times are
integer nanoseconds of a steady clock unless a name says otherwise.
"""

from __future__ import annotations

import threading
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

__all__ = [
    "CameraInput",
    "LatencyWindow",
    "PipelineSnapshot",
    "RateLimitedWarner",
    "camera_status",
    "pipeline_status",
]

_NS_PER_S = 1_000_000_000


@dataclass
class CameraInput:
    """Frame arrivals of one camera. Times are integer nanoseconds of a steady clock.

    ``window_*`` cover the frames since the last :meth:`take_rate`, which gives the input rate.
    ``bad_frames`` counts this camera's refused messages (images, tilt readings, CameraInfo).
    """

    name: str
    topic: str
    started_ns: int
    frames: int = 0
    last_frame_ns: int | None = None
    window_frames: int = 0
    window_start_ns: int | None = None
    bad_frames: int = 0

    def record_frame(self, now_ns: int) -> None:
        """Count one received image."""
        self.frames += 1
        self.window_frames += 1
        self.last_frame_ns = now_ns

    def silent_s(self, now_ns: int) -> float:
        """Seconds since the last frame, or since start when none has arrived."""
        since = self.started_ns if self.last_frame_ns is None else self.last_frame_ns
        return (now_ns - since) / _NS_PER_S

    def take_rate(self, now_ns: int) -> float:
        """Frames per second since the previous call (or since start), then start a new window."""
        start = self.started_ns if self.window_start_ns is None else self.window_start_ns
        elapsed_s = (now_ns - start) / _NS_PER_S
        rate = self.window_frames / elapsed_s if elapsed_s > 0 else 0.0
        self.window_frames = 0
        self.window_start_ns = now_ns
        return rate


class LatencyWindow:
    """The last ``size`` latencies (milliseconds) and their percentiles; thread-safe."""

    def __init__(self, size: int = 200) -> None:
        self._values: deque[float] = deque(maxlen=size)
        self._lock = threading.Lock()

    def add(self, value_ms: float) -> None:
        with self._lock:
            self._values.append(float(value_ms))

    def __len__(self) -> int:
        with self._lock:
            return len(self._values)

    def percentiles(self, *q: float) -> tuple[float, ...]:
        """Percentiles ``q`` (0-100) of the window, NaN each when it is empty."""
        with self._lock:
            values = np.array(self._values, dtype=np.float64)
        if values.size == 0:
            return tuple(float("nan") for _ in q)
        return tuple(float(v) for v in np.percentile(values, q))


class RateLimitedWarner:
    """Counts refused inputs by key and logs at most one warning per key per ``period_s``.

    Args:
        log: where a warning goes (e.g. ``node.get_logger().warning``).
        period_s: least seconds between two warnings of one key.
        clock_ns: steady time in nanoseconds (injectable for tests).
    """

    def __init__(
        self, log: Callable[[str], object], period_s: float, clock_ns: Callable[[], int]
    ) -> None:
        self._log = log
        self._period_ns = int(period_s * _NS_PER_S)
        self._clock_ns = clock_ns
        self._last_ns: dict[str, int] = {}
        self._since_last: Counter = Counter()
        self.counts: Counter = Counter()
        self._lock = threading.Lock()

    def warn(self, key: str, message: str) -> bool:
        """Count one ``key``; log ``message`` (with counts) unless logged recently. True: logged."""
        now = self._clock_ns()
        with self._lock:
            self.counts[key] += 1
            self._since_last[key] += 1
            last = self._last_ns.get(key)
            if last is not None and now - last < self._period_ns:
                return False
            since, total = self._since_last[key], self.counts[key]
            self._since_last[key] = 0
            self._last_ns[key] = now
        self._log(f"{message} [dropped; {key}: {since} since the last warning, {total} in all]")
        return True


def _kv(values: dict[str, object]) -> list[KeyValue]:
    return [KeyValue(key=key, value=str(value)) for key, value in values.items()]


def camera_status(
    node_name: str, camera: CameraInput, now_ns: int, timeout_s: float
) -> DiagnosticStatus:
    """``<node>: <camera> camera``: OK while receiving, WARN when no usable image came for over
    ``timeout_s`` (refused frames do not count as received).

    Values: ``topic``, ``frames``, ``rate_hz`` (since the previous report), ``silent_s``,
    ``bad_frames``. Takes the rate window (see :meth:`CameraInput.take_rate`).
    """
    rate_hz = camera.take_rate(now_ns)
    silent_s = camera.silent_s(now_ns)
    if silent_s > timeout_s:
        level = DiagnosticStatus.WARN
        what = "no image yet" if camera.last_frame_ns is None else "no image"
        message = f"{what} for {silent_s:.1f} s"
        if camera.bad_frames:
            message += f" ({camera.bad_frames} refused in all)"
    else:
        level = DiagnosticStatus.OK
        message = "receiving" if camera.frames else "waiting for the first image"
    return DiagnosticStatus(
        level=level,
        name=f"{node_name}: {camera.name} camera",
        message=message,
        hardware_id=camera.topic,
        values=_kv(
            {
                "topic": camera.topic,
                "frames": camera.frames,
                "rate_hz": f"{rate_hz:.2f}",
                "silent_s": f"{silent_s:.2f}",
                "bad_frames": camera.bad_frames,
            }
        ),
    )


@dataclass
class PipelineSnapshot:
    """The pipeline's state for one report.

    Attributes:
        lifecycle: the lifecycle state label (``unconfigured``, ``inactive``, ``active``, ...).
        mode: ``stereo``, ``left only`` / ``right only`` (the other camera silent), ``no input``.
        activation_error: why the last activation failed, ``""`` if it did not.
        pairs_processed, single_frames: pairs run through the pipeline; one-camera frames.
        dropped_busy, dropped_rate_limit: jobs replaced while the worker was busy / rate-limited.
        unpaired_left, unpaired_right: frames the time synchroniser dropped without a partner.
        ranges_published: matched objects published with a valid range.
        latency_ms: (p50, p99) from the input stamp to publication, milliseconds.
        processing_ms: (p50, p99) of the pipeline call alone, milliseconds.
        bad_frames: refused inputs by reason (summed over cameras).
        incompatible_qos: incompatible-QoS events on the subscriptions.
        errors: pipeline calls that raised.
        tilt_source: per camera, ``topic`` or ``parameter`` (fallback) for the last pair.
        backend: the inference backend running (``""`` while no model is loaded).
        backend_timings_ms: for ``backend = auto``, each tried backend's time for a batch of
            two images at activation, milliseconds.
        threads: CPU threads given to inference (0 while no model is loaded).
    """

    lifecycle: str
    mode: str
    activation_error: str = ""
    pairs_processed: int = 0
    single_frames: int = 0
    dropped_busy: int = 0
    dropped_rate_limit: int = 0
    unpaired_left: int = 0
    unpaired_right: int = 0
    ranges_published: int = 0
    latency_ms: tuple[float, float] = (float("nan"), float("nan"))
    processing_ms: tuple[float, float] = (float("nan"), float("nan"))
    bad_frames: dict[str, int] = field(default_factory=dict)
    incompatible_qos: int = 0
    errors: int = 0
    tilt_source: dict[str, str] = field(default_factory=dict)
    backend: str = ""
    backend_timings_ms: dict[str, float] = field(default_factory=dict)
    threads: int = 0


def _pipeline_level(s: PipelineSnapshot) -> tuple[int, str]:
    if s.activation_error:
        return DiagnosticStatus.ERROR, f"not active: {s.activation_error}"
    if s.lifecycle != "active":
        return DiagnosticStatus.WARN, f"{s.lifecycle}: the detector is not running"
    if s.mode in ("left only", "right only"):
        silent = "right" if s.mode == "left only" else "left"
        return (
            DiagnosticStatus.WARN,
            f"{silent} camera silent: detections from the {s.mode.split()[0]} camera only, "
            "no ranges",
        )
    if s.mode == "no input":
        return DiagnosticStatus.WARN, "no camera input"
    return DiagnosticStatus.OK, "ranging both cameras"


def pipeline_status(node_name: str, s: PipelineSnapshot) -> DiagnosticStatus:
    """``<node>: pipeline``: ERROR when activation failed, WARN when inactive or one-camera."""
    level, message = _pipeline_level(s)
    values: dict[str, object] = {
        "lifecycle": s.lifecycle,
        "mode": s.mode,
        "pairs_processed": s.pairs_processed,
        "single_frames": s.single_frames,
        "dropped_pairs": s.dropped_busy + s.dropped_rate_limit,
        "dropped_busy": s.dropped_busy,
        "dropped_rate_limit": s.dropped_rate_limit,
        "unpaired_left": s.unpaired_left,
        "unpaired_right": s.unpaired_right,
        "ranges_published": s.ranges_published,
        "latency_p50_ms": f"{s.latency_ms[0]:.1f}",
        "latency_p99_ms": f"{s.latency_ms[1]:.1f}",
        "processing_p50_ms": f"{s.processing_ms[0]:.1f}",
        "processing_p99_ms": f"{s.processing_ms[1]:.1f}",
        "bad_frames": sum(s.bad_frames.values()),
        "incompatible_qos": s.incompatible_qos,
        "errors": s.errors,
    }
    values.update({f"bad_frames.{k}": v for k, v in sorted(s.bad_frames.items())})
    values.update({f"tilt_source.{k}": v for k, v in sorted(s.tilt_source.items())})
    if s.backend:
        values["backend"] = s.backend
        values["threads"] = s.threads
        values.update(
            {f"backend_ms.{k}": f"{v:.1f}" for k, v in sorted(s.backend_timings_ms.items())}
        )
    return DiagnosticStatus(
        level=level,
        name=f"{node_name}: pipeline",
        message=message,
        hardware_id=node_name,
        values=_kv(values),
    )
