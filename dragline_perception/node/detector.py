"""The DragNet stereo detector node (``ros2 run dragline_perception detector``).

A lifecycle node (``rclpy.lifecycle``): *configure* creates its subscriptions, publishers and
diagnostics timer; *activate* loads the model (the heavy step) and starts the worker thread;
*deactivate* stops the worker and releases the model; *cleanup* destroys what configure made.
``main()`` configures and activates at start unless ``--no-autostart`` is given; without the
``ros2 lifecycle`` CLI the transitions are the node's ``~/change_state`` service or, in
Python, ``trigger_configure()`` / ``trigger_activate()``.

Inputs (topics are parameters, see :mod:`.parameters`):

* left and right ``sensor_msgs/Image`` (``image_transport = compressed``:
  ``sensor_msgs/CompressedImage`` on ``<image topic>/compressed``); subscription reliability
  ``image_reliability``, best-effort by default, which accepts reliable and best-effort
  publishers. An incompatible-QoS event is logged, naming the topic and the policy.
* the tilt sensors: ``geometry_msgs/Vector3Stamped`` on ``/camera/left/tilt`` and
  ``/camera/right/tilt``; ``vector.x`` is the camera's tilt in radians, the angle between the
  baseline and its optical axis (thesis theta, see :mod:`dragline_perception.ranging.camera`);
  ``vector.y``, ``vector.z`` are ignored; the header stamp is the reading's time.
  ``tilt_type = joint_state`` reads ``sensor_msgs/JointState`` ``position[0]`` instead. A pair uses
  each camera's newest reading within ``tilt_max_age_s`` of its image's stamp, else the static
  ``left_tilt_rad`` / ``right_tilt_rad`` (NaN by default: no range).
* optionally ``sensor_msgs/CameraInfo`` (``use_camera_info``), for each box's own bearing.

Per synchronised pair (:class:`~dragline_perception.ranging.sync.ApproximateTimeSync`,
``sync_slop_s``) the worker runs the shared :class:`~dragline_perception.pipeline.StereoPipeline`
(both views in one batch, match, range), built on activate by
:func:`~dragline_perception.pipeline.build_pipeline` from the parameters'
:class:`~dragline_perception.config.PipelineConfig`. A runtime parameter change makes a new
config and a new pipeline (sharing the loaded network), which the worker picks up at its next
job; nothing the worker is running is changed from another thread. The backend running
(``backend = auto``: the fastest measured at activation) and the timings are in the
diagnostics and publishes, with the input stamps and frames, the
per-camera detections, the matched objects and optionally a debug image
(:mod:`.live_messages` gives the encoding), and ``diagnostic_msgs/DiagnosticArray`` health once
per ``diagnostics_period_s``. A camera silent for over ``camera_timeout_s`` is reported WARN and
the other camera's frames are processed alone: detections go on, ranges stop. Bad input
(unknown encoding, data size mismatch, undecodable compressed data, non-finite tilt, bad
CameraInfo) is dropped, counted by reason and warned about at most once per ``warn_period_s``.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_policy_name_from_kind
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from visualization_msgs.msg import MarkerArray

from dragline_perception.config import cpu_threads
from dragline_perception.errors import ModelFileError, PerceptionError
from dragline_perception.node import outputs
from dragline_perception.node.dds import use_large_image_profile
from dragline_perception.node.health import (
    CameraInput,
    PipelineSnapshot,
    RateLimitedWarner,
    camera_status,
    pipeline_status,
)
from dragline_perception.node.inputs import SIDES, TILT_TYPES, StereoInputs
from dragline_perception.node.jobs import PairJob, SingleJob, run_pair, run_single
from dragline_perception.node.parameters import (
    PARAMETERS,
    SETTINGS_FIELDS,
    check_value,
    parameters_help,
    pipeline_config,
)
from dragline_perception.node.worker import LatestOnlyWorker
from dragline_perception.pipeline import PipelineConfig, StereoPipeline, build_pipeline
from dragline_perception.ranging.errors import RangingError
from dragline_perception.ranging.sync import ApproximateTimeSync

__all__ = ["CameraInput", "DetectorNode", "build_parser", "image_qos_profile", "main"]

NODE_NAME = "detector"
_NAMES = frozenset(p.name for p in PARAMETERS)
_RELIABILITY = {
    "best_effort": ReliabilityPolicy.BEST_EFFORT,
    "reliable": ReliabilityPolicy.RELIABLE,
}
_SENSOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT
)


def image_qos_profile(reliability: str = "best_effort", depth: int = 5) -> QoSProfile:
    """QoS for camera subscriptions: keep the last ``depth`` images, with the given reliability."""
    try:
        policy = _RELIABILITY[reliability]
    except KeyError:
        raise ValueError(
            f"image_reliability must be one of {sorted(_RELIABILITY)}, got {reliability!r}"
        ) from None
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=policy)


class DetectorNode(LifecycleNode):
    """The stereo detector as a lifecycle node; see the module docstring.

    Args:
        image_qos: QoS of the two image subscriptions; built from ``image_reliability`` and
            ``image_queue_depth`` when omitted.
        **node_kwargs: passed to :class:`rclpy.lifecycle.LifecycleNode` (``context``,
            ``parameter_overrides``, ``namespace``, ...).

    Attributes:
        pipeline: the :class:`StereoPipeline` while active (the model is loaded), else None.
            Replaced, never changed, when a parameter changes.
        cameras: per camera its :class:`CameraInput` (after configure).
    """

    def __init__(self, *, image_qos: QoSProfile | None = None, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        for p in PARAMETERS:
            self.declare_parameter(p.name, p.default, p.descriptor())
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._image_qos = image_qos
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._lifecycle = "unconfigured"
        self._activation_error = ""
        self._config: PipelineConfig | None = None
        self.pipeline: StereoPipeline | None = None
        self.cameras: dict[str, CameraInput] = {}
        self.worker: LatestOnlyWorker | None = None
        self._inputs: StereoInputs | None = None
        self._own_subscriptions: list[Any] = []
        self._own_timers: list[Any] = []
        self._diagnostics: Any | None = None
        self._outputs = outputs.Publishers()
        self._incompatible_qos = 0
        self._stats = outputs.Stats()

    # -- parameters ------------------------------------------------------------------------

    def _value(self, name: str) -> Any:
        return self.get_parameter(name).value

    def _values(self, overrides: Sequence[Parameter] = ()) -> dict[str, Any]:
        values = {p.name: self._value(p.name) for p in PARAMETERS}
        values.update({p.name: p.value for p in overrides})
        return values

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            reason = check_value(param.name, param.value) if param.name in _NAMES else ""
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        if any(p.name in SETTINGS_FIELDS for p in params):
            try:
                pipeline_config(self._values(params))
            except ValueError as err:
                return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        names = {p.name for p in params}
        if names & set(SETTINGS_FIELDS):
            self._config = pipeline_config(self._values())
            if self.pipeline is not None:  # runtime fields only: the loaded network is kept
                self.pipeline = self.pipeline.reconfigured(self._config)
        if "max_rate_hz" in names and self.worker is not None:
            self.worker.max_rate_hz = self._value("max_rate_hz")
        if self._inputs is not None and "sync_slop_s" in names:
            self._inputs.set_slop(self._value("sync_slop_s"))
        if self._inputs is not None and "tilt_max_age_s" in names:
            self._inputs.set_tilt_max_age(self._value("tilt_max_age_s"))

    # -- lifecycle -------------------------------------------------------------------------

    @property
    def lifecycle_state(self) -> str:
        """``unconfigured``, ``inactive`` or ``active``."""
        return self._lifecycle

    def autostart(self) -> bool:
        """Configure, then activate; True when the node ends active (errors are logged)."""
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return False
        return self.trigger_activate() == TransitionCallbackReturn.SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._configure()
        except (ValueError, RangingError) as err:
            self.get_logger().error(f"configure failed: {err}")
            self._destroy_entities()
            return TransitionCallbackReturn.FAILURE
        self._lifecycle = "inactive"
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            pipeline = build_pipeline(self._config)
        except (PerceptionError, ValueError, RuntimeError, OSError) as err:
            missing = isinstance(err, ModelFileError)
            hint = " (set model_path to a DragNet checkpoint)" if missing else ""
            self._activation_error = f"{err}{hint}"
            self.get_logger().error(f"activate failed, model not loaded: {self._activation_error}")
            return TransitionCallbackReturn.FAILURE
        self.pipeline = pipeline
        self._activation_error = ""
        result = super().on_activate(state)
        self._lifecycle = "active"
        self.worker.start()
        detector = pipeline.detector
        timings = ", ".join(f"{k} {v:.0f} ms" for k, v in detector.backend_timings_ms.items())
        self.get_logger().info(
            f"active: {len(pipeline.class_names)} classes, input "
            f"{detector.config.input_size} px, backend {detector.backend} on {detector.device}, "
            f"{cpu_threads(self._config.num_threads)} threads"
            + (f" (measured: {timings})" if timings else "")
        )
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_worker()
        self.pipeline = None
        self._lifecycle = "inactive"
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_worker()
        self.pipeline = None
        self._destroy_entities()
        self._lifecycle = "unconfigured"
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop_worker()
        self.pipeline = None
        self._destroy_entities()
        self._lifecycle = "finalized"
        return super().on_shutdown(state)

    def destroy_node(self) -> None:
        self._stop_worker()
        self.pipeline = None
        super().destroy_node()

    def _stop_worker(self) -> None:
        if self.worker is not None and not self.worker.stop():
            self.get_logger().warning("the worker thread did not stop within 5 s")

    # -- configure -------------------------------------------------------------------------

    def _configure(self) -> None:
        v = self._values()
        problems = [check_value(p.name, v[p.name]) for p in PARAMETERS]
        if any(problems):
            raise ValueError("; ".join(p for p in problems if p))
        self._config = pipeline_config(v)
        now_ns = self._steady.now().nanoseconds
        compressed = v["image_transport"] == "compressed"
        topics = {
            side: v[f"{side}_image_topic"] + ("/compressed" if compressed else "") for side in SIDES
        }
        self.cameras = {side: CameraInput(side, topics[side], now_ns) for side in SIDES}
        self._warner = RateLimitedWarner(
            self.get_logger().warning, v["warn_period_s"], lambda: self._steady.now().nanoseconds
        )
        self.worker = LatestOnlyWorker(
            self._process_job, v["max_rate_hz"], on_error=self._on_worker_error
        )
        self._inputs = StereoInputs(
            self.cameras,
            ApproximateTimeSync(v["sync_slop_s"], v["sync_queue_size"]),
            v["tilt_max_age_s"],
            compressed,
            self._warner,
            self.worker.submit,
            self._value,
        )
        self._stats = outputs.Stats()
        self._incompatible_qos = 0
        self._subscribe(v, topics, CompressedImage if compressed else Image)
        self._outputs = outputs.Publishers(
            detections={
                side: self.create_lifecycle_publisher(MarkerArray, v[f"{side}_detections_topic"], 5)
                for side in SIDES
                if v["publish_detections"]
            },
            matched=self.create_lifecycle_publisher(MarkerArray, v["matched_objects_topic"], 5)
            if v["publish_matched_objects"]
            else None,
            debug=self.create_lifecycle_publisher(Image, v["debug_image_topic"], 2)
            if v["publish_debug_image"]
            else None,
            rig_frame_id=v["rig_frame_id"],
            clock=self.get_clock(),
        )
        self._diagnostics = self.create_publisher(DiagnosticArray, v["diagnostics_topic"], 10)
        period_s = v["diagnostics_period_s"]
        self._own_timers.append(
            self.create_timer(period_s, self._publish_diagnostics, clock=self._steady)
        )

    def _subscribe(self, v: dict[str, Any], topics: dict[str, str], image_type: type) -> None:
        qos = self._image_qos or image_qos_profile(v["image_reliability"], v["image_queue_depth"])
        inputs = self._inputs
        subscriptions = []
        # Tilt and CameraInfo subscriptions first: an executor takes ready messages in the
        # order their subscriptions were created, so a tilt reading that arrives with its image
        # is stored before the image completes a pair and looks the reading up.
        for side in SIDES:
            subscriptions.append(
                self.create_subscription(
                    TILT_TYPES[v["tilt_type"]],
                    v[f"{side}_tilt_topic"],
                    lambda msg, side=side: inputs.on_tilt(side, msg),
                    _SENSOR_QOS,
                )
            )
            if v["use_camera_info"]:
                subscriptions.append(
                    self.create_subscription(
                        CameraInfo,
                        v[f"{side}_camera_info_topic"],
                        lambda msg, side=side: inputs.on_camera_info(side, msg),
                        _SENSOR_QOS,
                    )
                )
        for side in SIDES:
            events = SubscriptionEventCallbacks(incompatible_qos=self._qos_event(topics[side]))

            def on_image(msg: Any, side: str = side) -> None:
                active = self.pipeline is not None
                inputs.on_image(side, msg, self._steady.now().nanoseconds, active)

            subscriptions.append(
                self.create_subscription(
                    image_type, topics[side], on_image, qos, event_callbacks=events
                )
            )
        self._own_subscriptions += subscriptions

    def _destroy_entities(self) -> None:
        for publisher in self._outputs.all():
            self.destroy_lifecycle_publisher(publisher)
        self._outputs = outputs.Publishers()
        for subscription in self._own_subscriptions:
            self.destroy_subscription(subscription)
        for timer in self._own_timers:
            self.destroy_timer(timer)
        if self._diagnostics is not None:
            self.destroy_publisher(self._diagnostics)
        self._own_subscriptions, self._own_timers, self._diagnostics = [], [], None

    def _qos_event(self, topic: str) -> Callable[[Any], None]:
        def on_incompatible(info: Any) -> None:
            self._incompatible_qos += max(1, int(info.total_count_change))
            policy = qos_policy_name_from_kind(info.last_policy_kind)
            wanted = self._value("image_reliability")
            self.get_logger().warning(
                f"incompatible QoS on {topic}: a publisher's {policy} policy does not satisfy "
                f"this subscription (image_reliability={wanted}); nothing will arrive from it. "
                "Publish with a compatible policy, or set image_reliability:=best_effort."
            )

        return on_incompatible

    # -- processing (worker thread) --------------------------------------------------------

    def _process_job(self, job: PairJob | SingleJob) -> None:
        pipeline = self.pipeline  # read once: a parameter change swaps in a new one
        if pipeline is None:
            return
        if isinstance(job, PairJob):
            output = run_pair(pipeline, job, self._outputs.rig_frame_id)
            images = {"left": job.left.rgb, "right": job.right.rgb}
            self._stats.tilt_source = dict(job.tilt_source)
        else:
            output = run_single(pipeline, job)
            images = {job.frame.camera: job.frame.rgb}
        self._outputs.publish(output, images, self._stats)

    def _on_worker_error(self, err: BaseException) -> None:
        self._warner.warn("pipeline_error", f"pipeline failed on a frame: {err!r}")

    # -- diagnostics -----------------------------------------------------------------------

    def snapshot(self, now_ns: int | None = None) -> PipelineSnapshot:
        """The pipeline's counters now (after configure)."""
        now_ns = self._steady.now().nanoseconds if now_ns is None else now_ns
        worker, stats = self.worker, self._stats
        return PipelineSnapshot(
            lifecycle=self._lifecycle,
            mode=self._inputs.mode(now_ns),
            activation_error=self._activation_error,
            pairs_processed=stats.pairs,
            single_frames=stats.singles,
            dropped_busy=worker.dropped_busy,
            dropped_rate_limit=worker.dropped_rate_limit,
            unpaired_left=self._inputs.sync.dropped_left,
            unpaired_right=self._inputs.sync.dropped_right,
            ranges_published=stats.ranges,
            latency_ms=stats.latency_ms.percentiles(50, 99),
            processing_ms=stats.processing_ms.percentiles(50, 99),
            bad_frames=dict(self._warner.counts),
            incompatible_qos=self._incompatible_qos,
            errors=worker.errors,
            tilt_source=dict(stats.tilt_source),
            **self._backend_figures(),
        )

    def _backend_figures(self) -> dict[str, Any]:
        detector = getattr(self.pipeline, "detector", None)
        if detector is None or self._config is None:
            return {}
        return {
            "backend": str(getattr(detector, "backend", "")),
            "backend_timings_ms": dict(getattr(detector, "backend_timings_ms", {})),
            "threads": cpu_threads(self._config.num_threads),
        }

    def _publish_diagnostics(self) -> None:
        now_ns = self._steady.now().nanoseconds
        timeout_s = self._value("camera_timeout_s")
        name = self.get_name()
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [camera_status(name, self.cameras[side], now_ns, timeout_s) for side in SIDES]
        msg.status.append(pipeline_status(name, self.snapshot(now_ns)))
        self._diagnostics.publish(msg)


def build_parser() -> argparse.ArgumentParser:
    """Parser for the node's own command line; ROS arguments are removed before it runs."""
    parser = argparse.ArgumentParser(
        prog="detector",
        description=textwrap.fill(
            "The DragNet stereo detector node (lifecycle). Pairs the left and right camera "
            "images by stamp, detects both in one batch, matches and ranges them with the tilt "
            "readings, and publishes per-camera detections, matched objects with range, an "
            "optional debug image and /diagnostics. Configures and activates at start.",
            width=79,
        ),
        epilog=parameters_help() + "\n\nROS arguments pass through after --ros-args, e.g.\n"
        "  detector --ros-args -p model_path:=/path/dragnet.pt -p left_tilt_rad:=1.3",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--no-autostart",
        action="store_true",
        help="stay unconfigured; drive the lifecycle with the ~/change_state service",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``--help``, configure and activate (unless ``--no-autostart``), spin until Ctrl-C."""
    args = ["detector", *(sys.argv[1:] if argv is None else argv)]
    options = build_parser().parse_args(remove_ros_args(args)[1:])
    use_large_image_profile()  # before the participant exists (node/dds.py)
    rclpy.init(args=args)
    node: DetectorNode | None = None
    try:
        node = DetectorNode()
        if not options.no_autostart:
            node.autostart()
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
