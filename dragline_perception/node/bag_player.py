"""Play a rosbag2 onto live DDS topics (the pip ROS runtime has no ``ros2 bag play``).

:class:`BagPlayer` reads a bag with rosbags and publishes each message's CDR bytes unchanged
(``Publisher.publish`` of raw bytes), on the recorded topics, spaced by the recorded log times
divided by ``rate``. Headers and stamps are therefore exactly the recorded ones. Message types
are imported from the installed ROS 2 packages (``sensor_msgs/msg/Image`` ->
``sensor_msgs.msg.Image``); a topic whose type is not installed is skipped with a warning.
``dragline play BAG`` runs it from the command line.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["BagPlayer", "main", "ros_message_class"]


def ros_message_class(msgtype: str):
    """``pkg/msg/Name`` -> the rclpy message class, or None when the package is not installed."""
    package, _, name = msgtype.split("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError):
        return None


class BagPlayer(Node):
    """Publishes a bag's messages at their recorded pace (``rate`` x real time)."""

    def __init__(
        self,
        bag: str | Path,
        rate: float = 1.0,
        reliability: str = "reliable",
        **node_kwargs,
    ) -> None:
        super().__init__("bag_player", **node_kwargs)
        if rate <= 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        from rosbags.highlevel import AnyReader

        from dragline_perception import interfaces

        self.bag = Path(bag)
        self.rate = rate
        self._reader = AnyReader([self.bag], default_typestore=interfaces.register())
        self._reader.open()
        reliable = reliability == "reliable"
        policy = ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=policy)
        self._topic_publishers = {}
        for connection in self._reader.connections:
            cls = ros_message_class(connection.msgtype)
            if cls is None:
                self.get_logger().warning(
                    f"{connection.topic}: type {connection.msgtype} is not installed; skipped"
                )
                continue
            if connection.topic not in self._topic_publishers:
                self._topic_publishers[connection.topic] = self.create_publisher(
                    cls, connection.topic, qos
                )
        self.published = 0

    @property
    def topics(self) -> list[str]:
        return sorted(self._topic_publishers)

    def play(self, stop=None) -> int:
        """Publish every message in log-time order, sleeping to keep the pace; returns count.

        ``stop()`` (optional) is polled between messages; playing ends when it returns True.
        """
        start_wall = time.monotonic()
        start_log = None
        for connection, log_ns, raw in self._reader.messages():
            publisher = self._topic_publishers.get(connection.topic)
            if publisher is None:
                continue
            if start_log is None:
                start_log = log_ns
            due = start_wall + (log_ns - start_log) / 1e9 / self.rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if stop is not None and stop():
                break
            publisher.publish(bytes(raw))
            self.published += 1
        return self.published

    def destroy_node(self) -> None:
        self._reader.close()
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="dragline play",
        description="Publish a rosbag2 (MCAP or sqlite3) on its recorded topics over DDS, "
        "at the recorded pace times --rate, with the recorded stamps.",
    )
    parser.add_argument("bag", help="rosbag2 folder")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (1.0)")
    parser.add_argument("--reliability", choices=("reliable", "best_effort"), default="reliable")
    args = parser.parse_args(argv)
    import rclpy

    rclpy.init()
    player = None
    try:
        player = BagPlayer(args.bag, args.rate, args.reliability)
        time.sleep(1.0)  # let subscribers discover the publishers
        count = player.play()
        print(f"published {count} messages on {len(player.topics)} topics")
    except KeyboardInterrupt:
        pass
    except Exception as err:  # a bag that does not open: say so plainly
        print(f"dragline play: {err}", file=sys.stderr)
        return 1
    finally:
        if player is not None:
            player.destroy_node()
        rclpy.try_shutdown()
    return 0
