"""The detector node over real DDS: frames in, detections, ranges and diagnostics out.

A peer node (``make_rig``, see conftest) plays the sample bag's frames (synthetic scenes
when there is no bag) as left/right ``sensor_msgs/Image`` with tilt readings, and records what
the detector publishes. Every wait is bounded; images are small and torch uses one thread.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, Image
from visualization_msgs.msg import MarkerArray

from dragline_perception.detection.detector import Detector
from dragline_perception.node.detector import DetectorNode
from dragline_perception.node.parameters import PARAMETERS
from dragline_perception.pipeline import PipelineConfig, StereoFrame, StereoPipeline
from dragline_perception.results import DetectionArray, MatchedObjectArray

TEST_PARAMETERS = {
    "backend": "eager",  # as _replay's detector: the same floats
    "num_threads": 1,  # the machine is shared (0 would take all cores but one)
    "score_threshold": 0.2,
    "use_camera_info": False,
    "camera_timeout_s": 0.5,
    "max_rate_hz": 0.0,
    "diagnostics_period_s": 0.25,
}


@pytest.fixture
def make_detector(context, executor, plumbing_checkpoint):
    """``make_detector(activate=True, **parameters)``: a DetectorNode spun by ``executor``."""
    nodes = []

    def make(activate: bool = True, **parameters) -> DetectorNode:
        values = {"model_path": str(plumbing_checkpoint), **TEST_PARAMETERS, **parameters}
        node = DetectorNode(
            context=context,
            parameter_overrides=[Parameter(k, value=v) for k, v in values.items()],
        )
        nodes.append(node)
        if activate:
            assert node.autostart()
        executor.add_node(node)
        return node

    yield make
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()


def _replay(
    detector: Detector, rig, matched: MatchedObjectArray
) -> tuple[DetectionArray, DetectionArray, MatchedObjectArray]:
    """What bag replay makes of the pair the node matched: the shared pipeline on the same
    images and tilts, turned into results by results.py (no node code involved)."""
    stamp_ns = matched.header.stamp_ns
    pair = rig.pairs[rig.played[stamp_ns]]
    frame = StereoFrame(pair.left, pair.right, pair.left_tilt_rad, pair.right_tilt_rad, stamp_ns)
    pipeline = StereoPipeline(detector, PipelineConfig(score_threshold=0.2))
    result = pipeline.process(frame)
    names = pipeline.class_names
    return (
        DetectionArray.from_detections(
            result.left, result.left_size, "left", stamp_ns, "left_camera", names
        ),
        DetectionArray.from_detections(
            result.right, result.right_size, "right", stamp_ns, "right_camera", names
        ),
        MatchedObjectArray.from_result(result, "stereo_rig", names),
    )


def test_lifecycle_loads_the_model_only_on_activate(make_detector, helpers):
    node = make_detector(activate=False)
    assert node.lifecycle_state == "unconfigured" and node.pipeline is None

    def topics() -> set[str]:  # the node's own, not the whole graph's (other tests linger)
        return {s.topic_name for s in node.subscriptions} | {p.topic_name for p in node.publishers}

    assert "/camera/left/image_raw" not in topics()
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.lifecycle_state == "inactive" and node.pipeline is None
    assert {"/camera/left/image_raw", "/camera/right/tilt", "/detector/matched_objects"} <= topics()
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert node.pipeline is not None and len(node.pipeline.class_names) == 3
    assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    assert node.pipeline is None
    assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    assert "/camera/left/image_raw" not in topics()
    services = {name for name, _ in node.get_service_names_and_types()}
    assert {"/detector/change_state", "/detector/get_state"} <= services


def test_activation_without_a_model_file_fails_plainly(make_detector, make_rig, helpers, tmp_path):
    node = make_detector(activate=False, model_path=str(tmp_path / "missing.pt"))
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.FAILURE
    assert node.pipeline is None and node.lifecycle_state == "inactive"
    rig = make_rig(play=False)

    def error_reported() -> bool:
        status = rig.last_status().get("pipeline")
        return status is not None and status.level == DiagnosticStatus.ERROR

    assert helpers.spin_until(node.executor, error_reported)
    assert "does not exist" in rig.last_status()["pipeline"].message


@pytest.mark.parametrize("reliability", ["reliable", "best_effort"])
def test_pairs_give_detections_ranges_and_diagnostics_matching_replay(
    make_detector, make_rig, helpers, stereo_source, plumbing_checkpoint, reliability
):
    node = make_detector()
    rig = make_rig(reliability)

    def enough() -> bool:
        status = rig.last_status().get("pipeline")
        return (
            len(rig.matched) >= 3
            and all(len(rig.detections[side]) >= 3 for side in ("left", "right"))
            and status is not None
            and int(helpers.values(status)["pairs_processed"]) >= 3
        )

    assert helpers.spin_until(node.executor, enough), (
        len(rig.matched),
        [s.message for s in rig.last_status().values()],
    )
    for side in ("left", "right"):
        for record in rig.detections[side]:
            assert record.header.stamp_ns in rig.played  # the input stamp, unchanged
            assert record.header.frame_id == f"{side}_camera"
            assert record.camera == side
    assert all(m.header.stamp_ns in rig.played for m in rig.matched)
    assert all(m.header.frame_id == "stereo_rig" for m in rig.matched)
    objects = [obj for m in rig.matched for obj in m.objects]
    if stereo_source.kind == "synthetic":  # the same image on both sides: all detections match
        assert objects and all(math.isfinite(obj.range_m) for obj in objects)
        assert all(
            obj.left_angle_rad == 1.3 and obj.right_angle_rad == 1.2 for obj in objects
        )
    pipeline = helpers.values(rig.last_status()["pipeline"])
    assert rig.last_status()["pipeline"].level == DiagnosticStatus.OK
    assert pipeline["tilt_source.left"] == "topic" and pipeline["mode"] == "stereo"
    ranged = sum(math.isfinite(o.range_m) for o in objects)
    assert int(pipeline["ranges_published"]) >= ranged  # it may count some not received yet
    assert float(pipeline["latency_p50_ms"]) > 0.0
    # Replay of the same input says exactly what the node published.
    detector = Detector.from_file(plumbing_checkpoint, "eager", "cpu")
    by_stamp = {
        side: {r.header.stamp_ns: r for r in rig.detections[side]} for side in rig.sides
    }
    for matched in rig.matched[:3]:
        left, right, expected = _replay(detector, rig, matched)
        stamp_ns = matched.header.stamp_ns
        assert helpers.nan_equal(matched, expected)
        assert by_stamp["left"][stamp_ns] == left and by_stamp["right"][stamp_ns] == right


def test_silent_right_camera_warns_and_left_detections_go_on(make_detector, make_rig, helpers):
    node = make_detector()
    rig = make_rig()
    assert helpers.spin_until(node.executor, lambda: len(rig.matched) >= 2)
    rig.sides = {"left"}  # the right camera stops
    stopped_ns = max(rig.played)

    def warned_and_left_goes_on() -> bool:
        status = rig.last_status()
        late = [r for r in rig.detections["left"] if r.header.stamp_ns > stopped_ns]
        return (
            len(late) >= 3
            and status["right"].level == DiagnosticStatus.WARN
            and status["pipeline"].level == DiagnosticStatus.WARN
            and int(helpers.values(status["pipeline"])["single_frames"]) >= 1
        )

    assert helpers.spin_until(node.executor, warned_and_left_goes_on), [
        (s.name, s.message) for s in rig.last_status().values()
    ]
    status = rig.last_status()
    assert status["left"].level == DiagnosticStatus.OK
    assert "no image for" in status["right"].message
    assert status["pipeline"].message.startswith("right camera silent")
    assert helpers.values(status["pipeline"])["mode"] == "left only"
    assert int(helpers.values(status["pipeline"])["single_frames"]) >= 1
    assert all(m.header.stamp_ns <= stopped_ns + 10**8 for m in rig.matched)  # no ranges


def test_bad_frames_are_counted_and_do_not_stop_the_node(make_detector, make_rig, helpers):
    node = make_detector()
    rig = make_rig(play=False)
    assert helpers.spin_until(node.executor, rig.connected)
    image = rig.pairs[0].left
    stamp = rig.node.get_clock().now().nanoseconds
    odd = helpers.rgb_message(image, stamp, "left_camera", encoding="yuv422_odd")
    short = helpers.rgb_message(image, stamp, "right_camera")
    short.data = bytes(short.data)[:-7]
    rig.publishers["left"].publish(odd)
    rig.publishers["right"].publish(short)
    rig.publishers["left_tilt"].publish(helpers.tilt_message(float("nan"), stamp))
    rig.node.create_timer(0.05, rig.step)  # then good frames

    def counted() -> bool:
        values = helpers.values(rig.last_status()["pipeline"]) if rig.diagnostics else {}
        return (
            all(
                int(values.get(f"bad_frames.{k}", 0)) >= 1
                for k in ("unknown_encoding", "size_mismatch", "nan_tilt")
            )
            and len(rig.matched) >= 2
        )

    assert helpers.spin_until(node.executor, counted), helpers.values(rig.last_status()["pipeline"])
    status = rig.last_status()
    assert int(helpers.values(status["left"])["bad_frames"]) >= 2  # encoding and tilt
    assert int(helpers.values(status["right"])["bad_frames"]) >= 1
    assert node.worker.errors == 0


def test_score_threshold_changes_at_runtime(make_detector, make_rig, helpers):
    node = make_detector()
    rig = make_rig()
    assert helpers.spin_until(
        node.executor, lambda: any(r.detections for r in rig.detections["left"])
    )
    result = node.set_parameters([Parameter("score_threshold", value=1.0)])[0]
    assert result.successful
    changed_ns = max(rig.played)

    def empty_after_change() -> bool:
        late = [r for r in rig.detections["left"] if r.header.stamp_ns > changed_ns]
        return len(late) >= 2

    assert helpers.spin_until(node.executor, empty_after_change)
    late = [r for r in rig.detections["left"] if r.header.stamp_ns > changed_ns]
    assert all(not r.detections for r in late)
    assert not node.set_parameters([Parameter("score_threshold", value=1.5)])[0].successful
    assert not node.set_parameters([Parameter("model_path", value="/elsewhere.pt")])[0].successful
    assert node.set_parameters([Parameter("max_rate_hz", value=5.0)])[0].successful
    assert node.worker.max_rate_hz == 5.0


def test_a_parameter_change_swaps_in_a_new_pipeline_on_the_same_network(make_detector):
    node = make_detector()
    before = node.pipeline
    assert node.set_parameters([Parameter("iou_threshold", value=0.3)])[0].successful
    after = node.pipeline
    assert after is not before
    assert after.config.iou_threshold == 0.3 and before.config.iou_threshold != 0.3
    assert after.detector.model is before.detector.model  # not loaded again
    assert node.set_parameters([Parameter("score_threshold", value=0.7)])[0].successful
    assert node.pipeline.detector.settings.score_threshold == 0.7  # reaches post-processing
    assert before.detector.settings.score_threshold == 0.2  # the old one is left as it was


def test_auto_backend_is_the_fastest_measured_and_reported(make_detector):
    node = make_detector(backend="auto")
    snapshot = node.snapshot()
    assert snapshot.backend in snapshot.backend_timings_ms
    fastest = min(snapshot.backend_timings_ms, key=snapshot.backend_timings_ms.get)
    assert snapshot.backend == fastest and snapshot.threads == 1


def test_reliable_subscription_reports_a_best_effort_publisher(make_detector, make_rig, helpers):
    node = make_detector(activate=False, image_reliability="reliable")
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    rig = make_rig("best_effort", play=False)
    assert helpers.spin_until(node.executor, lambda: node.snapshot().incompatible_qos >= 1)
    assert rig.publishers["left"].get_subscription_count() == 0  # nothing can flow


def test_every_parameter_is_declared_with_a_descriptor(make_detector):
    node = make_detector(activate=False)
    for spec in PARAMETERS:
        descriptor = node.describe_parameter(spec.name)
        assert descriptor.description == spec.description
        assert descriptor.read_only == (not spec.runtime), spec.name
    runtime = {p.name for p in PARAMETERS if p.runtime}
    assert {"score_threshold", "iou_threshold", "max_rate_hz", "left_tilt_rad"} <= runtime
    assert {"model_path", "left_image_topic", "device"}.isdisjoint(runtime)


def test_help_lists_every_parameter():
    out = subprocess.run(
        [sys.executable, "-m", "dragline_perception.node.detector", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    assert "--no-autostart" in out
    assert all(f" {p.name} (" in out for p in PARAMETERS)


def test_topics_carry_message_types_that_ship_with_ros(make_detector):
    node = make_detector(activate=False, use_camera_info=True)
    node.trigger_configure()
    types = {s.topic_name: s.msg_type for s in [*node.subscriptions, *node.publishers]}
    assert types["/camera/left/image_raw"] is Image
    assert types["/camera/left/tilt"] is Vector3Stamped
    assert types["/camera/left/camera_info"] is CameraInfo
    for topic in ("/detector/left/detections", "/detector/right/detections"):
        assert types[topic] is MarkerArray
    assert types["/detector/matched_objects"] is MarkerArray
    assert types["/diagnostics"] is DiagnosticArray


def _camera_info(width: int, height: int) -> CameraInfo:
    info = CameraInfo(width=width, height=height)
    info.k = [200.0, 0.0, (width - 1) / 2, 0.0, 200.0, (height - 1) / 2, 0.0, 0.0, 1.0]
    return info


def test_compressed_images_joint_state_tilts_camera_info_and_debug_image(
    make_detector, make_rig, helpers, stereo_source
):
    node = make_detector(
        image_transport="compressed",
        tilt_type="joint_state",
        use_camera_info=True,
        publish_debug_image=True,
    )
    height, width = stereo_source.pairs[0].left.shape[:2]
    rig = make_rig(
        transport="compressed", tilt_type="joint_state", camera_info=_camera_info(width, height)
    )

    def enough() -> bool:
        return len(rig.matched) >= 3 and len(rig.debug_images) >= 2

    assert helpers.spin_until(node.executor, enough), (len(rig.matched), len(rig.debug_images))
    debug = rig.debug_images[-1]
    assert (debug.width, debug.height, debug.encoding) == (2 * width, height, "rgb8")
    assert helpers.time_ns(debug.header.stamp) in rig.played
    objects = [obj for m in rig.matched[1:] for obj in m.objects]
    if stereo_source.kind == "synthetic":
        # Same image both sides: equal bearings b, theta1 = tilt1 - b and theta2 = tilt2 + b.
        assert objects
        for obj in objects:
            assert obj.left_angle_rad + obj.right_angle_rad == pytest.approx(2.5)
        assert any(abs(obj.left_angle_rad - 1.3) > 1e-3 for obj in objects)
    # the diagnostics timer may not have published since the first pair (a loaded machine)
    def reported() -> bool:
        status = rig.last_status().get("pipeline")
        return status is not None and "tilt_source.left" in helpers.values(status)

    assert helpers.spin_until(node.executor, reported)
    status = helpers.values(rig.last_status()["pipeline"])
    assert status["tilt_source.left"] == "topic" and status["bad_frames"] == "0"


def test_main_no_autostart_is_driven_through_the_lifecycle_services(
    context, executor, helpers, plumbing_checkpoint, ros_domain_id
):
    env = {**os.environ, "ROS_DOMAIN_ID": str(ros_domain_id)}
    command = [sys.executable, "-m", "dragline_perception.node.detector", "--no-autostart"]
    # A namespace of its own: no service left in the graph by an earlier test can answer.
    command += [
        "--ros-args",
        "-r",
        "__ns:=/no_autostart",
        "-p",
        f"model_path:={plumbing_checkpoint}",
    ]
    process = subprocess.Popen(command, env=env, stderr=subprocess.PIPE, text=True)
    client_node = rclpy.create_node("lifecycle_client", context=context)
    executor.add_node(client_node)
    get_state = client_node.create_client(GetState, "/no_autostart/detector/get_state")
    change_state = client_node.create_client(ChangeState, "/no_autostart/detector/change_state")

    def call(client, request):
        future = client.call_async(request)
        assert helpers.spin_until(executor, future.done, 30.0), "no answer from the node"
        return future.result()

    try:
        assert helpers.spin_until(executor, lambda: change_state.service_is_ready(), 30.0)
        assert call(get_state, GetState.Request()).current_state.label == "unconfigured"
        for transition in (Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE):
            request = ChangeState.Request()
            request.transition.id = transition
            assert call(change_state, request).success
        assert call(get_state, GetState.Request()).current_state.label == "active"
    finally:
        executor.remove_node(client_node)
        client_node.destroy_node()
        process.send_signal(signal.SIGINT)
        try:
            _, stderr = process.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            _, stderr = process.communicate()
    assert process.returncode == 0, stderr
    assert "Traceback" not in stderr
