"""The DragNet stereo detector node (``ros2 run dragline_perception detector``).

What it does today: subscribes to the left and right camera images, counts frames per camera and
publishes ``diagnostic_msgs/DiagnosticArray`` on ``/diagnostics`` once a second with each
camera's frame count and input rate, at WARN level when a camera has sent nothing for more than
2 s. It runs no detector yet: the detection, stereo matching and ranging pipeline (thesis
chapter 4) lands with later issues, and will plug into this node's image callbacks.

Parameters:
    left_image_topic (str): left camera ``sensor_msgs/Image`` topic, default
        ``/camera/left/image_raw``.
    right_image_topic (str): right camera topic, default ``/camera/right/image_raw``.
    image_reliability (str): ``best_effort`` (default; matches both reliable and best-effort
        publishers) or ``reliable``. Ignored when the constructor is given ``image_qos``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import Image

__all__ = ["CameraInput", "DetectorNode", "image_qos_profile", "main"]

NODE_NAME = "detector"
IMAGE_QUEUE_DEPTH = 5
_NS_PER_S = 1_000_000_000
_RELIABILITY = {
    "best_effort": ReliabilityPolicy.BEST_EFFORT,
    "reliable": ReliabilityPolicy.RELIABLE,
}


def image_qos_profile(reliability: str = "best_effort") -> QoSProfile:
    """QoS for camera subscriptions: keep the last 5 images, with the given reliability."""
    try:
        policy = _RELIABILITY[reliability]
    except KeyError:
        raise ValueError(
            f"image_reliability must be one of {sorted(_RELIABILITY)}, got {reliability!r}"
        ) from None
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=IMAGE_QUEUE_DEPTH, reliability=policy)


@dataclass
class CameraInput:
    """Frame arrivals of one camera. Times are integer nanoseconds of a steady clock.

    ``window_*`` cover the frames since the last :meth:`take_rate`, which gives the input rate.
    """

    name: str
    topic: str
    started_ns: int
    frames: int = 0
    last_frame_ns: int | None = None
    window_frames: int = 0
    window_start_ns: int | None = None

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


class DetectorNode(Node):
    """Subscribes to both camera images and reports their input on ``/diagnostics``.

    Args:
        image_qos: QoS of the two image subscriptions; built from the ``image_reliability``
            parameter (depth 5) when omitted.
        diagnostics_period_s: seconds between ``/diagnostics`` messages.
        silence_warn_s: a camera silent for longer than this is reported at WARN level.
        **node_kwargs: passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``,
            ``namespace``, ...).
    """

    def __init__(
        self,
        *,
        image_qos: QoSProfile | None = None,
        diagnostics_period_s: float = 1.0,
        silence_warn_s: float = 2.0,
        **node_kwargs: Any,
    ) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        left_topic = self.declare_parameter("left_image_topic", "/camera/left/image_raw").value
        right_topic = self.declare_parameter("right_image_topic", "/camera/right/image_raw").value
        reliability = self.declare_parameter("image_reliability", "best_effort").value
        qos = image_qos if image_qos is not None else image_qos_profile(reliability)

        self._silence_warn_s = silence_warn_s
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        now_ns = self._steady.now().nanoseconds
        self.cameras = {
            "left": CameraInput("left", left_topic, now_ns),
            "right": CameraInput("right", right_topic, now_ns),
        }
        for camera in self.cameras.values():
            self.create_subscription(Image, camera.topic, self._frame_callback(camera), qos)
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(diagnostics_period_s, self._publish_diagnostics, clock=self._steady)

    def _frame_callback(self, camera: CameraInput) -> Callable[[Image], None]:
        def on_image(_msg: Image) -> None:
            camera.record_frame(self._steady.now().nanoseconds)

        return on_image

    def _publish_diagnostics(self) -> None:
        now_ns = self._steady.now().nanoseconds
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self._camera_status(camera, now_ns) for camera in self.cameras.values()]
        self._diagnostics.publish(msg)

    def _camera_status(self, camera: CameraInput, now_ns: int) -> DiagnosticStatus:
        rate_hz = camera.take_rate(now_ns)
        silent_s = camera.silent_s(now_ns)
        if silent_s > self._silence_warn_s:
            level = DiagnosticStatus.WARN
            what = "no image yet" if camera.last_frame_ns is None else "no image"
            message = f"{what} for {silent_s:.1f} s"
        else:
            level = DiagnosticStatus.OK
            message = "receiving" if camera.frames else "waiting for the first image"
        return DiagnosticStatus(
            level=level,
            name=f"{self.get_name()}: {camera.name} camera",
            message=message,
            hardware_id=camera.topic,
            values=[
                KeyValue(key="topic", value=camera.topic),
                KeyValue(key="frames", value=str(camera.frames)),
                KeyValue(key="rate_hz", value=f"{rate_hz:.2f}"),
                KeyValue(key="silent_s", value=f"{silent_s:.2f}"),
            ],
        )


def build_parser() -> argparse.ArgumentParser:
    """Parser for the node's own command line; ROS arguments are removed before it runs."""
    return argparse.ArgumentParser(
        prog="detector",
        description=(
            "The DragNet stereo detector node. Subscribes to the left and right camera images "
            "and publishes per-camera input diagnostics on /diagnostics; the detection pipeline "
            "is not wired in yet."
        ),
        epilog=(
            "ROS arguments pass through after --ros-args, e.g. "
            "--ros-args -p left_image_topic:=/cam0/image_raw -p image_reliability:=reliable"
        ),
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``--help``, then spin the node until Ctrl-C and shut down cleanly."""
    args = ["detector", *(sys.argv[1:] if argv is None else argv)]
    build_parser().parse_args(remove_ros_args(args)[1:])
    rclpy.init(args=args)
    node: DetectorNode | None = None
    try:
        node = DetectorNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
