"""The node fed the committed sample bag over real DDS says exactly what `dragline replay`
writes for the same bag, and what replay writes is read back by mcap_ros2's decoder (an
independent implementation that parses the .msg definitions embedded in the MCAP).

Both run the bundled DragNet, so this also checks that the node publishes detections and
finite ranges with the input stamps on real sample frames.
"""

import dataclasses
import math
import threading
import time
import warnings

import pytest
import rclpy
import torch
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from visualization_msgs.msg import MarkerArray

from dragline_perception.bags.convert import (
    as_stored,
    detection_array_from_message,
    matched_array_from_message,
)
from dragline_perception.bags.reading import bag_custom_data
from dragline_perception.bags.replay import replay
from dragline_perception.demo import SAMPLE_BAG
from dragline_perception.detection.detector import BUNDLED_MODEL
from dragline_perception.node.bag_player import BagPlayer
from dragline_perception.node.detector import DetectorNode
from dragline_perception.node.live_messages import (
    detection_array_from_markers,
    matched_array_from_markers,
)
from dragline_perception.pipeline import PipelineConfig, build_pipeline

pytestmark = pytest.mark.skipif(
    not (BUNDLED_MODEL.exists() and SAMPLE_BAG.exists()), reason="bundled model or sample bag"
)


def same(a, b) -> bool:
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and same(a.as_record(), b.as_record())
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(map(same, a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    if isinstance(a, float) and isinstance(b, float):
        # float32 fields may differ in the last bit: the two runs' convolutions need not
        # round identically (measured: at most 1 ulp of float32 on this CPU).
        return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-7)
    return a == b


@pytest.fixture(scope="module")
def baseline_m() -> float:
    return float(bag_custom_data(SAMPLE_BAG)["dragline_perception.baseline_m"])


@pytest.fixture(scope="module")
def replayed(tmp_path_factory, baseline_m):
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("replay") / "results"
    config = PipelineConfig(baseline_m=baseline_m, backend="eager", device="cpu", num_threads=1)
    pipeline = build_pipeline(config)  # the builder the node runs, on the same config
    replay(SAMPLE_BAG, out, pipeline, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from mcap_ros2.reader import read_ros2_messages

        messages = list(read_ros2_messages(next(out.glob("*.mcap"))))
    records: dict[str, dict[int, object]] = {"left": {}, "right": {}, "matched": {}}
    for m in messages:
        topic = m.channel.topic
        if topic.endswith("matched_objects"):
            record = matched_array_from_message(m.ros_msg)
            records["matched"][record.header.stamp_ns] = record
        else:
            record = detection_array_from_message(m.ros_msg)
            records[record.camera][record.header.stamp_ns] = record
    return records


@pytest.fixture(scope="module")
def published(ros_domain_id, baseline_m):
    torch.set_num_threads(1)
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    got: dict[str, list[dict]] = {"left": [], "right": [], "matched": []}
    nodes = []
    executor = MultiThreadedExecutor(num_threads=3, context=context)
    try:
        detector = DetectorNode(
            context=context,
            parameter_overrides=[
                Parameter("image_transport", value="compressed"),
                Parameter("baseline_m", value=baseline_m),
                Parameter("num_threads", value=1),
                Parameter("backend", value="eager"),
                Parameter("device", value="cpu"),
                Parameter("max_rate_hz", value=0.0),
            ],
        )
        nodes.append(detector)
        assert detector.autostart()
        listener = Node("listener", context=context)
        nodes.append(listener)
        for side in ("left", "right"):
            listener.create_subscription(
                MarkerArray,
                f"/detector/{side}/detections",
                lambda msg, side=side: got[side].append(detection_array_from_markers(msg)),
                100,
            )
        listener.create_subscription(
            MarkerArray,
            "/detector/matched_objects",
            lambda msg: got["matched"].append(matched_array_from_markers(msg)),
            100,
        )
        player = BagPlayer(SAMPLE_BAG, rate=2.0, context=context)
        nodes.append(player)
        for node in nodes:
            executor.add_node(node)
        threading.Thread(target=executor.spin, daemon=True).start()
        time.sleep(1.5)  # discovery
        player.play()
        deadline = time.monotonic() + 10
        while len(got["matched"]) < 90 and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        executor.shutdown(timeout_sec=2)
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()
    return got


def diff(a, b, path=""):
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return diff(a.as_record(), b.as_record(), path)
    if isinstance(a, dict):
        return [d for k in a for d in diff(a[k], b.get(k), path + "/" + str(k))]
    if isinstance(a, list | tuple):
        if len(a) != len(b):
            return [(path, "len", len(a), len(b))]
        pairs = enumerate(zip(a, b, strict=True))
        return [d for i, (x, y) in pairs for d in diff(x, y, f"{path}[{i}]")]
    return [] if same(a, b) else [(path, a, b)]


def test_node_publishes_ranges_with_the_input_stamps(published, replayed):
    assert len(published["matched"]) >= 20  # of 100 pairs at 4 pairs/s (busy pairs drop)
    stamps = set(replayed["matched"])  # the bag's left-image stamps
    assert all(m.header.stamp_ns in stamps for m in published["matched"])
    ranged = [
        o.range_m for m in published["matched"] for o in m.objects
        if math.isfinite(o.range_m)
    ]
    assert len(ranged) >= 20
    assert all(5.0 < r < 2000.0 for r in ranged)


def _tilted(matched) -> bool:
    return all(
        math.isfinite(o.left_angle_rad) and math.isfinite(o.right_angle_rad)
        for o in matched.objects
    )


def test_node_and_replay_say_the_same(published, replayed):
    # Detections do not depend on the tilts: every published array is compared. A matched
    # array is compared when the node had both tilt readings for the pair: tilt and image
    # topics are not ordered with each other over DDS, so a reading can still come late (then
    # the node falls back to the tilt parameters, NaN here); replay reads the bag in log-time
    # order and always has it. The test below bounds how often that happens.
    compared = 0
    for key in ("left", "right"):
        for record in published[key]:
            expected = replayed[key][record.header.stamp_ns]
            assert same(as_stored(record), expected), (key, diff(as_stored(record), expected))
            compared += 1
    assert compared >= 40
    tilted = [m for m in published["matched"] if _tilted(m)]
    assert tilted
    for record in tilted:
        expected = replayed["matched"][record.header.stamp_ns]
        assert same(as_stored(record), expected), diff(as_stored(record), expected)


def test_node_has_both_tilts_for_nearly_every_pair(published):
    # Tilt subscriptions are created before the image subscriptions, so a reading that comes
    # with its image is stored first (before that, 18 of 67 pairs had both: 2026-12-13).
    tilted = [m for m in published["matched"] if _tilted(m)]
    assert len(tilted) >= 0.9 * len(published["matched"]), (len(tilted), len(published["matched"]))
