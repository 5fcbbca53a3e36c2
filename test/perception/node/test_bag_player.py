"""The bag player publishes a bag's recorded CDR over real DDS: what a subscriber receives
equals what rosbags wrote (stamps included), at the recorded pace."""

import threading
import time

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from dragline_perception.node.bag_player import BagPlayer, ros_message_class

TOPIC = "/camera/left/tilt"


def write_tilt_bag(path, count=5, period_ns=50_000_000):
    store = get_typestore(Stores.ROS2_JAZZY)
    Vec = store.types["geometry_msgs/msg/Vector3Stamped"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    start = 1_700_000_000_000_000_000
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(TOPIC, Vec.__msgtype__, typestore=store)
        for i in range(count):
            stamp = start + i * period_ns
            msg = Vec(
                Header(Time(stamp // 10**9, stamp % 10**9), "left_camera"),
                Vector3(1.0 + 0.01 * i, 0.0, 0.0),
            )
            writer.write(conn, stamp, store.serialize_cdr(msg, Vec.__msgtype__))
    return start, count, period_ns


def test_message_class_lookup():
    assert ros_message_class("geometry_msgs/msg/Vector3Stamped") is Vector3Stamped
    assert ros_message_class("no_such_pkg/msg/Thing") is None


def test_player_publishes_the_recorded_messages(tmp_path, ros_domain_id):
    start, count, period = write_tilt_bag(tmp_path / "bag")
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    received = []
    try:
        listener = Node("listener", context=context)
        qos = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)
        listener.create_subscription(Vector3Stamped, TOPIC, received.append, qos)
        player = BagPlayer(tmp_path / "bag", rate=1.0, context=context)
        assert player.topics == [TOPIC]
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(listener)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        deadline = time.monotonic() + 10
        while not player.get_subscriptions_info_by_topic(TOPIC) and time.monotonic() < deadline:
            time.sleep(0.05)
        began = time.monotonic()
        assert player.play() == count
        took = time.monotonic() - began
        while len(received) < count and time.monotonic() < deadline:
            time.sleep(0.05)
        executor.shutdown(timeout_sec=2)
        player.destroy_node()
        listener.destroy_node()
    finally:
        context.try_shutdown()
    assert len(received) == count
    for i, msg in enumerate(received):
        stamp = start + i * period
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp, 10**9)
        assert msg.header.frame_id == "left_camera"
        assert msg.vector.x == 1.0 + 0.01 * i
    assert took >= (count - 1) * period / 1e9 * 0.9  # the recorded pace, not as fast as possible
