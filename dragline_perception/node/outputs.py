"""The node's outputs: publishing one job's results, counting what went out.

Kept apart from :mod:`.detector` so the node class only wires callbacks. Everything here runs
in the worker thread. (The model is loaded by :func:`dragline_perception.pipeline.build_pipeline`,
the loader bag replay uses too.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from rclpy.clock import Clock
from std_msgs.msg import Header

from dragline_perception.node.debug_image import render_debug_image
from dragline_perception.node.health import LatencyWindow
from dragline_perception.node.images import rgb_to_image
from dragline_perception.node.jobs import JobOutput
from dragline_perception.node.live_messages import (
    detection_array_to_markers,
    matched_array_to_markers,
    ns_to_time,
)

__all__ = ["Publishers", "Stats"]


@dataclass
class Stats:
    """Counters of published output; the latency windows are thread-safe.

    Attributes:
        pairs, singles: pairs and one-camera frames published.
        ranges: matched objects published with a finite range.
        latency_ms: input stamp to publication (ROS clock), milliseconds.
        processing_ms: the pipeline call alone, milliseconds.
        tilt_source: per camera, where the last pair's tilt came from.
    """

    pairs: int = 0
    singles: int = 0
    ranges: int = 0
    latency_ms: LatencyWindow = field(default_factory=LatencyWindow)
    processing_ms: LatencyWindow = field(default_factory=LatencyWindow)
    tilt_source: dict[str, str] = field(default_factory=dict)


@dataclass
class Publishers:
    """Lifecycle publishers of one configuration (None / missing key: output turned off)."""

    detections: dict[str, Any] = field(default_factory=dict)
    matched: Any | None = None
    debug: Any | None = None
    rig_frame_id: str = "stereo_rig"
    clock: Clock | None = None

    def all(self) -> list[Any]:
        """Every publisher held."""
        return [
            *self.detections.values(),
            *(p for p in (self.matched, self.debug) if p is not None),
        ]

    def publish(self, output: JobOutput, images: dict[str, np.ndarray], stats: Stats) -> None:
        """Publish a job's results (and the debug image), then count them in ``stats``."""
        for side, array in output.detections.items():
            publisher = self.detections.get(side)
            if publisher is not None:
                publisher.publish(detection_array_to_markers(array))
        if output.matched is not None and self.matched is not None:
            self.matched.publish(matched_array_to_markers(output.matched))
        if self.debug is not None:
            self.debug.publish(self._debug_image(output, images))
        self._count(output, stats)

    def _stamp_ns(self, output: JobOutput) -> int:
        if output.matched is not None:
            return output.matched.header.stamp_ns
        return next(iter(output.detections.values())).header.stamp_ns

    def _debug_image(self, output: JobOutput, images: dict[str, np.ndarray]):
        canvas = render_debug_image(
            images.get("left"),
            images.get("right"),
            output.detections.get("left"),
            output.detections.get("right"),
            output.matched,
        )
        header = Header(stamp=ns_to_time(self._stamp_ns(output)), frame_id=self.rig_frame_id)
        return rgb_to_image(canvas, header)

    def _count(self, output: JobOutput, stats: Stats) -> None:
        stats.processing_ms.add(1000.0 * output.seconds)
        if output.matched is None:
            stats.singles += 1
        else:
            stats.pairs += 1
            stats.ranges += sum(1 for obj in output.matched.objects if math.isfinite(obj.range_m))
        if self.clock is not None:
            latency_ns = self.clock.now().nanoseconds - self._stamp_ns(output)
            stats.latency_ms.add(latency_ns / 1e6)
