"""Fixtures of the node tests: a plumbing model, stereo frames, and a camera rig over real DDS.

* ``plumbing_checkpoint``: a random-weights DragNet small enough for tests (3 classes, 96 px
  input, 10 detections an image), saved with ``save_checkpoint``. Its batch-norm statistics are
  set from a few scenes, so its detections depend on the image (a fresh network's features are
  constant); it detects arbitrary things, which is all plumbing needs.
* ``stereo_source``: frames from the sample bag ``dragline_perception/sample_data/stereo_cycle``
  (or the bag named by ``DRAGLINE_SAMPLE_BAG``) when it exists, read with rosbags: raw or
  compressed images, Vector3Stamped or JointState tilts; else synthetic scenes with the same
  image on both sides (so every detection matches and is ranged).
* ``rig``: a peer node that plays frames and tilts to the detector and records what it
  publishes; each test has its own rclpy context on the session's DDS domain (test/conftest).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import rclpy
import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, JointState
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from dragline_perception.data.synthetic import generate_scene
from dragline_perception.detection.classes import CLASS_NAMES
from dragline_perception.detection.config import DragNetConfig
from dragline_perception.detection.model import build_dragnet, save_checkpoint
from dragline_perception.detection.preprocess import images_to_tensor
from dragline_perception.node.live_messages import (
    detection_array_from_markers,
    matched_array_from_markers,
    ns_to_time,
    time_to_ns,
)

WAIT_S = 10.0
SAMPLE_BAG = Path(
    os.environ.get(
        "DRAGLINE_SAMPLE_BAG",  # another bag for these tests, e.g. to try one before adding it
        Path(__file__).resolve().parents[3] / "dragline_perception/sample_data/stereo_cycle",
    )
)
LEFT_TILT, RIGHT_TILT = 1.3, 1.2  # radians, used when a source has no tilt readings
SIZE = (160, 120)  # synthetic frames, width x height


@pytest.fixture(scope="session", autouse=True)
def one_torch_thread():
    """Small models on one torch thread (the machine is shared), then restore the count."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(scope="session")
def plumbing_checkpoint(tmp_path_factory) -> Path:
    torch.manual_seed(0)
    config = DragNetConfig(
        input_size=96,
        width_multiplier=0.25,
        class_names=CLASS_NAMES[:3],
        max_detections=10,
        max_detections_per_class=10,
    )
    model = build_dragnet(config)
    for module in model.modules():
        if isinstance(module, torch.nn.BatchNorm2d):
            module.momentum = None  # cumulative average over the one batch below
            module.reset_running_stats()
    scenes = [generate_scene(seed, *SIZE)[0] for seed in range(100, 108)]
    model.train()
    with torch.no_grad():
        model(images_to_tensor(scenes, config.input_size))
    for conv in model.head.class_convs:
        torch.nn.init.constant_(conv.bias, -1.0)  # scores around 0.3-0.6
    path = tmp_path_factory.mktemp("model") / "plumbing.pt"
    save_checkpoint(path, model.eval())
    return path


@dataclass(frozen=True)
class StereoPair:
    """One pair to play: RGB images and the tilt readings (radians) sent with them."""

    left: np.ndarray
    right: np.ndarray
    left_tilt_rad: float
    right_tilt_rad: float


@dataclass
class StereoSource:
    kind: str  # "bag" or "synthetic"
    pairs: list[StereoPair]


def _bag_image(msg, msgtype: str) -> np.ndarray:
    """An rgb8 / bgr8 Image or a CompressedImage of the bag as RGB (independent of the node)."""
    if msgtype == "sensor_msgs/msg/CompressedImage":
        import cv2

        return cv2.imdecode(np.asarray(msg.data, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1].copy()
    pixels = np.asarray(msg.data, dtype=np.uint8).reshape(msg.height, msg.step)
    pixels = pixels[:, : 3 * msg.width].reshape(msg.height, msg.width, 3)
    if msg.encoding == "bgr8":
        return np.ascontiguousarray(pixels[:, :, ::-1])
    assert msg.encoding == "rgb8", f"sample bag image encoding {msg.encoding!r} not handled"
    return pixels.copy()


def _bag_tilt(msg, msgtype: str) -> float:
    """Vector3Stamped ``vector.x`` or JointState ``position[0]``, radians."""
    if msgtype == "sensor_msgs/msg/JointState":
        return float(msg.position[0])
    return float(msg.vector.x)


_BAG_IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
_BAG_TILT_TYPES = ("geometry_msgs/msg/Vector3Stamped", "sensor_msgs/msg/JointState")


def _read_bag(path: Path, count: int) -> list[StereoPair]:
    """The first ``count`` left/right image pairs of the bag with the nearest tilt readings."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    images: dict[str, list[tuple[int, np.ndarray]]] = {"left": [], "right": []}
    tilts: dict[str, list[tuple[int, float]]] = {"left": [], "right": []}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, _, raw in reader.messages():
            sides = [side for side in ("left", "right") if side in connection.topic]
            if len(sides) != 1:
                continue
            side, msgtype = sides[0], connection.msgtype
            if msgtype in _BAG_IMAGE_TYPES and len(images[side]) < count:
                msg = reader.deserialize(raw, msgtype)
                images[side].append((time_to_ns(msg.header.stamp), _bag_image(msg, msgtype)))
            elif msgtype in _BAG_TILT_TYPES:
                msg = reader.deserialize(raw, msgtype)
                tilts[side].append((time_to_ns(msg.header.stamp), _bag_tilt(msg, msgtype)))
            if all(len(images[side]) >= count for side in images) and all(tilts.values()):
                if min(t[-1][0] for t in tilts.values()) > images["left"][-1][0]:
                    break
    assert images["left"] and images["right"], f"no left/right images in {path}"

    def tilt(side: str, stamp_ns: int, default: float) -> float:
        if not tilts[side]:
            return default
        return min(tilts[side], key=lambda reading: abs(reading[0] - stamp_ns))[1]

    return [
        StereoPair(left, right, tilt("left", stamp, LEFT_TILT), tilt("right", stamp, RIGHT_TILT))
        for (stamp, left), (_, right) in zip(images["left"], images["right"], strict=False)
    ]


@pytest.fixture(scope="session")
def stereo_source() -> StereoSource:
    if SAMPLE_BAG.exists():
        return StereoSource("bag", _read_bag(SAMPLE_BAG, 8))
    pairs = []
    for seed in range(8):
        image = generate_scene(seed, *SIZE)[0]
        pairs.append(StereoPair(image, image, LEFT_TILT, RIGHT_TILT))
    return StereoSource("synthetic", pairs)


@pytest.fixture
def context(ros_domain_id):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id)
    yield ctx
    ctx.try_shutdown()


@pytest.fixture
def executor(context):
    ex = SingleThreadedExecutor(context=context)
    yield ex
    ex.shutdown(timeout_sec=2.0)


def spin_until(executor, done: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        if done():
            return True
    return False


def rgb_message(rgb: np.ndarray, stamp_ns: int, frame_id: str, encoding: str = "rgb8") -> Image:
    height, width = rgb.shape[:2]
    msg = Image(height=height, width=width, encoding=encoding, step=3 * width)
    msg.header = Header(stamp=ns_to_time(stamp_ns), frame_id=frame_id)
    msg.data = np.ascontiguousarray(rgb).tobytes()
    return msg


def compressed_message(rgb: np.ndarray, stamp_ns: int, frame_id: str) -> CompressedImage:
    import cv2

    ok, png = cv2.imencode(".png", np.ascontiguousarray(rgb[:, :, ::-1]))
    assert ok
    msg = CompressedImage(format="rgb8; png compressed bgr8")
    msg.header = Header(stamp=ns_to_time(stamp_ns), frame_id=frame_id)
    msg.data = png.tobytes()
    return msg


def tilt_message(value: float, stamp_ns: int, kind: str = "vector3_stamped"):
    header = Header(stamp=ns_to_time(stamp_ns), frame_id="tilt")
    if kind == "joint_state":
        return JointState(header=header, name=["camera_tilt"], position=[float(value)])
    msg = Vector3Stamped(header=header)
    msg.vector.x = float(value)
    return msg


def diagnostic_values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def statuses(msg: DiagnosticArray) -> dict[str, DiagnosticStatus]:
    """By the last word before "camera" or the section: ``left``, ``right``, ``pipeline``."""
    return {s.name.rsplit(": ", 1)[1].split()[0]: s for s in msg.status}


@dataclass
class Rig:
    """A peer node: camera and tilt publishers, and recorders of the detector's outputs.

    ``played`` maps each published stamp (ns) to the index of its pair in ``pairs``.
    """

    node: Node
    pairs: list[StereoPair]
    publishers: dict[str, object]
    detections: dict[str, list[dict]] = field(default_factory=lambda: {"left": [], "right": []})
    matched: list[dict] = field(default_factory=list)
    diagnostics: list[DiagnosticArray] = field(default_factory=list)
    played: dict[int, int] = field(default_factory=dict)
    sides: set[str] = field(default_factory=lambda: {"left", "right"})
    transport: str = "raw"
    tilt_type: str = "vector3_stamped"
    camera_info: CameraInfo | None = None
    debug_images: list[Image] = field(default_factory=list)
    _next: int = 0
    _tick: int = 0
    _stamp_ns: int | None = None

    def step(self) -> None:
        """One half period: alternately the tilts of the next pair (its stamp taken now), then
        that pair's images with the same stamp. The half period between them lets the tilt
        reading arrive first, so the node pairs each image pair with its own tilts."""
        self._tick += 1
        if self._tick % 2:
            self._stamp_ns = self.node.get_clock().now().nanoseconds
            pair = self.pairs[self._next % len(self.pairs)]
            for side in sorted(self.sides):
                tilt = pair.left_tilt_rad if side == "left" else pair.right_tilt_rad
                reading = tilt_message(tilt, self._stamp_ns, self.tilt_type)
                self.publishers[f"{side}_tilt"].publish(reading)
                if self.camera_info is not None:
                    self.publishers[f"{side}_info"].publish(self.camera_info)
            return
        index = self._next % len(self.pairs)
        self._next += 1
        pair, stamp_ns = self.pairs[index], self._stamp_ns
        self.played[stamp_ns] = index
        make = compressed_message if self.transport == "compressed" else rgb_message
        for side in sorted(self.sides):
            image = pair.left if side == "left" else pair.right
            self.publishers[side].publish(make(image, stamp_ns, f"{side}_camera"))

    def last_status(self) -> dict[str, DiagnosticStatus]:
        return statuses(self.diagnostics[-1]) if self.diagnostics else {}

    def connected(self) -> bool:
        """Every camera publisher sees the detector's subscription."""
        return all(self.publishers[side].get_subscription_count() > 0 for side in self.sides)


@pytest.fixture
def make_rig(context, executor, stereo_source):
    """``make_rig(reliability="reliable", period_s=0.1, ...)``: a playing :class:`Rig`
    (``transport="compressed"``, ``tilt_type="joint_state"`` and ``camera_info`` as options)."""
    nodes = []

    def make(
        reliability: str = "reliable",
        period_s: float = 0.1,
        play: bool = True,
        transport: str = "raw",
        tilt_type: str = "vector3_stamped",
        camera_info: CameraInfo | None = None,
    ) -> Rig:
        node = rclpy.create_node(f"rig_{len(nodes)}", context=context)
        nodes.append(node)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=5,
            reliability=(
                ReliabilityPolicy.RELIABLE
                if reliability == "reliable"
                else ReliabilityPolicy.BEST_EFFORT
            ),
        )
        image_type, suffix = (
            (CompressedImage, "/compressed")
            if transport == "compressed"
            else (
                Image,
                "",
            )
        )
        tilt_type_ = JointState if tilt_type == "joint_state" else Vector3Stamped
        publishers = {}
        for side in ("left", "right"):
            topic = f"/camera/{side}/image_raw{suffix}"
            publishers[side] = node.create_publisher(image_type, topic, qos)
            publishers[f"{side}_tilt"] = node.create_publisher(
                tilt_type_, f"/camera/{side}/tilt", 10
            )
            publishers[f"{side}_info"] = node.create_publisher(
                CameraInfo, f"/camera/{side}/camera_info", 10
            )
        rig = Rig(
            node,
            stereo_source.pairs,
            publishers,
            transport=transport,
            tilt_type=tilt_type,
            camera_info=camera_info,
        )
        for side in ("left", "right"):
            node.create_subscription(
                MarkerArray,
                f"/detector/{side}/detections",
                lambda msg, side=side: rig.detections[side].append(
                    detection_array_from_markers(msg)
                ),
                20,
            )
        node.create_subscription(
            MarkerArray,
            "/detector/matched_objects",
            lambda msg: rig.matched.append(matched_array_from_markers(msg)),
            20,
        )
        node.create_subscription(DiagnosticArray, "/diagnostics", rig.diagnostics.append, 20)
        node.create_subscription(Image, "/detector/debug_image", rig.debug_images.append, 5)
        if play:
            node.create_timer(period_s / 2, rig.step)
        executor.add_node(node)
        return rig

    yield make
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()


def nan_equal(a, b) -> bool:
    """Equality with NaN == NaN, through nested results (as records), dicts and tuples."""
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and nan_equal(a.as_record(), b.as_record())
    if isinstance(a, dict):
        return (
            isinstance(b, dict) and a.keys() == b.keys() and all(nan_equal(a[k], b[k]) for k in a)
        )
    if isinstance(a, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(map(nan_equal, a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


@pytest.fixture
def helpers():
    """Module-level helpers of this conftest, for the test modules (no package imports)."""
    return type(
        "Helpers",
        (),
        {
            "spin_until": staticmethod(spin_until),
            "statuses": staticmethod(statuses),
            "values": staticmethod(diagnostic_values),
            "rgb_message": staticmethod(rgb_message),
            "tilt_message": staticmethod(tilt_message),
            "compressed_message": staticmethod(compressed_message),
            "nan_equal": staticmethod(nan_equal),
            "time_ns": staticmethod(time_to_ns),
            "WAIT_S": WAIT_S,
        },
    )
