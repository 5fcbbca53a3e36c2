"""Real DDS traffic through the pip ROS 2 runtime, and the detector node's input diagnostics.

Each test gets its own rclpy context on a DDS domain chosen from the pid (see conftest), with
discovery limited to localhost. Every wait is bounded. The node's detection pipeline is tested
in ``test/perception/node/``; here it stays configured but inactive (no model), which still
counts and reports the camera input.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import Image

from dragline_perception.node.detector import CameraInput, DetectorNode, image_qos_profile

WAIT_S = 10.0
IMAGE_BYTES = bytes(range(4 * 3 * 3))  # 4 x 3 pixels, rgb8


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


@pytest.fixture
def ros_env(ros_domain_id):
    """Environment for a child process on the same DDS domain."""
    return {**os.environ, "ROS_DOMAIN_ID": str(ros_domain_id)}


def spin_until(executor, done: Callable[[], bool], timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if done():
            return True
    return False


def _stop(process: subprocess.Popen) -> str:
    """Ctrl-C a child ROS process so it leaves DDS cleanly; kill it if it hangs. Returns stderr."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        _, stderr = process.communicate(timeout=WAIT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        _, stderr = process.communicate()
    return stderr


def make_image() -> Image:
    image = Image(height=3, width=4, encoding="rgb8", is_bigendian=0, step=4 * 3)
    image.header.frame_id = "left_camera"
    image.data = IMAGE_BYTES
    return image


PUBLISHER_SCRIPT = textwrap.dedent(
    """
    import time
    import rclpy
    from sensor_msgs.msg import Image

    rclpy.init()
    node = rclpy.create_node("image_publisher")
    pub = node.create_publisher(Image, "/test/image", 10)
    image = Image(height=3, width=4, encoding="rgb8", is_bigendian=0, step=12)
    image.header.frame_id = "left_camera"
    image.data = bytes(range(36))
    deadline = time.monotonic() + 15.0
    try:
        while rclpy.ok() and time.monotonic() < deadline:
            pub.publish(image)
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    """
)


def test_image_crosses_dds_from_another_process(context, executor, ros_env):
    listener = rclpy.create_node("image_listener", context=context)
    executor.add_node(listener)
    received: list[Image] = []
    listener.create_subscription(Image, "/test/image", received.append, 10)
    publisher = subprocess.Popen(
        [sys.executable, "-c", PUBLISHER_SCRIPT],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        got = spin_until(executor, lambda: bool(received) or publisher.poll() is not None)
    finally:
        stderr = _stop(publisher)
    assert got and received, f"no image within {WAIT_S} s; publisher stderr:\n{stderr}"
    assert publisher.returncode == 0, stderr
    image = received[0]
    assert (image.height, image.width, image.encoding, image.step) == (3, 4, "rgb8", 12)
    assert image.header.frame_id == "left_camera"
    assert bytes(image.data) == IMAGE_BYTES


def _status_by_camera(msg: DiagnosticArray) -> dict[str, DiagnosticStatus]:
    return {s.name.rsplit(": ", 1)[1].split()[0]: s for s in msg.status}


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_detector_reports_left_frames_and_silent_right_camera(context, executor):
    detector = DetectorNode(context=context)
    detector.trigger_configure()  # inactive: input is counted, no model is loaded
    camera = rclpy.create_node("left_camera_stub", context=context)
    executor.add_node(detector)
    executor.add_node(camera)
    # A reliable publisher: the detector's best-effort subscription must still match it.
    left = camera.create_publisher(Image, "/camera/left/image_raw", 10)
    camera.create_timer(0.05, lambda: left.publish(make_image()))
    reports: list[DiagnosticArray] = []
    camera.create_subscription(DiagnosticArray, "/diagnostics", reports.append, 10)

    def left_ok_and_right_warned() -> bool:
        if not reports:
            return False
        status = _status_by_camera(reports[-1])
        left_frames = int(_values(status["left"])["frames"])
        return (
            left_frames > 0
            and status["left"].level == DiagnosticStatus.OK
            and status["right"].level == DiagnosticStatus.WARN
        )

    # The right camera turns WARN after 1 s of silence (camera_timeout_s); diagnostics come
    # once a second.
    assert spin_until(executor, left_ok_and_right_warned), [
        [(s.name, s.level, s.message) for s in r.status] for r in reports
    ]
    status = _status_by_camera(reports[-1])
    left_values, right_values = _values(status["left"]), _values(status["right"])
    assert status["left"].hardware_id == "/camera/left/image_raw"
    assert status["right"].hardware_id == "/camera/right/image_raw"
    assert int(left_values["frames"]) > 0
    assert float(left_values["rate_hz"]) > 0.0
    assert right_values["frames"] == "0"
    assert float(right_values["rate_hz"]) == 0.0
    assert float(right_values["silent_s"]) >= 1.0  # WARN means > 1 s; the value is rounded
    assert "no image yet" in status["right"].message
    assert status["pipeline"].level == DiagnosticStatus.WARN  # inactive
    assert _values(status["pipeline"])["lifecycle"] == "inactive"
    # Once a second: the first reports follow node start by about 1 s each.
    assert 1 <= len(reports) <= 6


def test_detector_topics_and_reliability_are_parameters(context):
    detector = DetectorNode(
        context=context,
        parameter_overrides=[
            Parameter("left_image_topic", value="/cam0/image"),
            Parameter("right_image_topic", value="/cam1/image"),
            Parameter("image_reliability", value="reliable"),
        ],
    )
    detector.trigger_configure()
    assert detector.get_name() == "detector"
    assert detector.cameras["left"].topic == "/cam0/image"
    assert detector.cameras["right"].topic == "/cam1/image"
    subscribed = {name for name, _ in detector.get_topic_names_and_types()}
    assert {"/cam0/image", "/cam1/image", "/diagnostics"} <= subscribed
    detector.destroy_node()


def test_image_qos_defaults_to_best_effort_depth_5():
    qos = image_qos_profile()
    assert qos.depth == 5
    assert qos.reliability == ReliabilityPolicy.BEST_EFFORT
    assert image_qos_profile("reliable").reliability == ReliabilityPolicy.RELIABLE
    with pytest.raises(ValueError, match="image_reliability must be one of"):
        image_qos_profile("sometimes")


def test_camera_input_counts_rate_and_silence():
    s = 1_000_000_000
    camera = CameraInput("left", "/camera/left/image_raw", started_ns=10 * s)
    assert camera.silent_s(12 * s) == 2.0  # silent since start
    for k in range(5):
        camera.record_frame(10 * s + k * s // 10)
    assert camera.take_rate(11 * s) == 5.0  # 5 frames over the first second
    assert camera.take_rate(13 * s) == 0.0  # window restarted at 11 s
    assert camera.frames == 5
    assert camera.silent_s(13 * s) == pytest.approx(2.6)  # last frame at 10.4 s


def test_detector_main_spins_until_sigint(context, executor, ros_env):
    listener = rclpy.create_node("diagnostics_listener", context=context)
    executor.add_node(listener)
    reports: list[DiagnosticArray] = []
    listener.create_subscription(DiagnosticArray, "/diagnostics", reports.append, 10)
    node = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dragline_perception.node.detector",
            "--ros-args",
            "-p",
            "left_image_topic:=/main_test/left",
        ],
        env=ros_env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        got = spin_until(executor, lambda: bool(reports) or node.poll() is not None)
    finally:
        stderr = _stop(node)
    assert got and reports, f"no /diagnostics from the node; stderr:\n{stderr}"
    assert reports[0].status[0].hardware_id == "/main_test/left"
    # main() configured and tried to activate: active with the bundled model, or (while
    # there is none) inactive with an ERROR that says the model file is missing.
    pipeline = _status_by_camera(reports[0])["pipeline"]
    if _values(pipeline)["lifecycle"] != "active":
        assert pipeline.level == DiagnosticStatus.ERROR and "model" in pipeline.message
    assert node.returncode == 0, stderr
    assert "Traceback" not in stderr
