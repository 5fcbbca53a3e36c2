"""End-to-end latency and sustained pair rate of the detector node over real DDS, on this CPU.

    .venv/bin/python bench/node_latency.py [--seconds 60] [--rate-hz 15] [--threads N]
        [--backend auto|eager|torchscript|opencv] [--model PATH] [--max-rate-hz 15]
        [--width 640 --height 480] [--cameras-in process|same]

Without ``--threads`` and ``--backend`` the node runs on its own defaults (what a user gets).
By default the cameras and the receiver run in a second process, as camera drivers do on a
machine (``--cameras-in same`` puts them in the node's process, sharing its interpreter).

Three things on a private DDS domain (localhost discovery): the detector
node (``DetectorNode``, configured and activated as ``main()`` does), a camera node that plays
two ``--width`` x ``--height`` rgb8 streams at ``--rate-hz`` with tilt readings (synthetic scenes
rendered before the clock starts; each pair is stamped when it is published), and a subscriber
that receives the matched-object messages and measures stamp-to-receive latency (ROS clock,
the same machine). The first ``--warmup-s`` seconds are not measured. One line of progress a
second; the last line is JSON with ``pair_rate_hz`` (matched messages received per second),
``p50_ms``, ``p99_ms``, ``dropped_pairs`` (pairs the node dropped, busy or rate-limited),
``frames_in`` (images the node received), and more: ``pairs_sent``, ``unpaired_frames``,
``processing_p50_ms`` (the pipeline call alone), ``max_ms``, the model used and the thread count.

The model is ``--model``, else the bundled ``dragnet.pt``, else (before it exists) a
random-weights DragNet of the bundled configuration (``models/dragnet_bundled.toml``): the same
network cost, but untrained detections, so post-processing may cost a little less.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
import torch  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from dragline_perception.data.synthetic import generate_scene  # noqa: E402
from dragline_perception.detection.config import DragNetConfig  # noqa: E402
from dragline_perception.detection.detector import BUNDLED_MODEL  # noqa: E402
from dragline_perception.detection.model import build_dragnet, save_checkpoint  # noqa: E402
from dragline_perception.node.dds import use_large_image_profile  # noqa: E402
from dragline_perception.node.detector import DetectorNode  # noqa: E402
from dragline_perception.node.images import rgb_to_image  # noqa: E402
from dragline_perception.node.live_messages import time_to_ns  # noqa: E402

BUNDLED_CONFIG = (
    Path(__file__).resolve().parents[1] / "dragline_perception/models/dragnet_bundled.toml"
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measured time, s")
    parser.add_argument("--warmup-s", type=float, default=3.0, help="unmeasured start, s")
    parser.add_argument("--rate-hz", type=float, default=15.0, help="camera frame rate")
    parser.add_argument("--max-rate-hz", type=float, default=15.0, help="the node's rate limit")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--threads", type=int, default=None,
                        help="the node's num_threads (default: the node's own default)")
    parser.add_argument("--backend", default=None,
                        help="the node's backend (default: the node's own default)")
    parser.add_argument("--cameras-in", choices=("process", "same"), default="process",
                        help="cameras and receiver in a second process (default) or in this one")
    parser.add_argument("--default-dds", action="store_true",
                        help="Fast DDS's own defaults instead of the node's large-image profile")
    parser.add_argument("--role", choices=("all", "cameras"), default="all",
                        help=argparse.SUPPRESS)  # the second process
    parser.add_argument("--model", type=Path, default=None, help="DragNet checkpoint")
    parser.add_argument("--scenes", type=int, default=8, help="distinct pre-rendered pairs")
    parser.add_argument("--domain-id", type=int, default=1 + os.getpid() % 232)
    return parser.parse_args(argv)


def model_path(args: argparse.Namespace, workdir: Path) -> tuple[Path, str]:
    """The checkpoint to run and how it was chosen."""
    if args.model is not None:
        return args.model, str(args.model)
    if BUNDLED_MODEL.exists():
        return BUNDLED_MODEL, "bundled"
    path = workdir / "random.pt"
    torch.manual_seed(0)
    save_checkpoint(path, build_dragnet(DragNetConfig.from_toml(BUNDLED_CONFIG)))
    return path, "random weights, bundled config"


def render_pairs(args: argparse.Namespace) -> list[tuple[Image, Image]]:
    """Pre-built rgb8 messages (stamps set when published); right = left shifted 8 px."""
    pairs = []
    for seed in range(args.scenes):
        left = generate_scene(seed, args.width, args.height)[0]
        right = np.ascontiguousarray(np.roll(left, -8, axis=1))
        pairs.append(
            (
                rgb_to_image(left, Header(frame_id="left_camera")),
                rgb_to_image(right, Header(frame_id="right_camera")),
            )
        )
    return pairs


class Camera:
    """Plays the pairs at the camera rate, tilts first, both images with one stamp."""

    def __init__(self, context: Context, pairs: list[tuple[Image, Image]], rate_hz: float):
        self.node = rclpy.create_node("bench_cameras", context=context)
        self.pairs = pairs
        self.sent = 0
        self.image = {
            side: self.node.create_publisher(Image, f"/camera/{side}/image_raw", 5)
            for side in ("left", "right")
        }
        self.tilt = {
            side: self.node.create_publisher(Vector3Stamped, f"/camera/{side}/tilt", 10)
            for side in ("left", "right")
        }
        self.node.create_timer(1.0 / rate_hz, self.publish)

    def publish(self) -> None:
        left, right = self.pairs[self.sent % len(self.pairs)]
        stamp = self.node.get_clock().now().to_msg()
        for side, value in (("left", 1.3), ("right", 1.2)):
            reading = Vector3Stamped()
            reading.header.stamp = stamp
            reading.vector.x = value
            self.tilt[side].publish(reading)
        for side, msg in (("left", left), ("right", right)):
            msg.header.stamp = stamp
            self.image[side].publish(msg)
        self.sent += 1


class Receiver:
    """Latency of each matched-object message: receive time minus its stamp, ms."""

    def __init__(self, context: Context) -> None:
        self.node = rclpy.create_node("bench_receiver", context=context)
        self.latencies_ms: list[float] = []
        self.measuring = False
        self.node.create_subscription(MarkerArray, "/detector/matched_objects", self.on_matched, 20)

    def on_matched(self, msg: MarkerArray) -> None:
        now_ns = self.node.get_clock().now().nanoseconds
        if self.measuring and msg.markers:
            self.latencies_ms.append((now_ns - time_to_ns(msg.markers[0].header.stamp)) / 1e6)


def counters(node: DetectorNode) -> dict[str, int]:
    snapshot = node.snapshot()
    return {
        "frames_in": sum(camera.frames for camera in node.cameras.values()),
        "dropped_pairs": snapshot.dropped_busy + snapshot.dropped_rate_limit,
        "unpaired_frames": snapshot.unpaired_left + snapshot.unpaired_right,
        "pairs_processed": snapshot.pairs_processed,
    }


def cameras_main(args: argparse.Namespace) -> int:
    """The second process: cameras and receiver. Prints ``MEASURING`` when the measured window
    starts and, at its end, one JSON line with the latencies and the pairs sent."""
    pairs = render_pairs(args)
    context = Context()
    rclpy.init(context=context, domain_id=args.domain_id)
    camera, receiver = Camera(context, pairs, args.rate_hz), Receiver(context)
    executor = SingleThreadedExecutor(context=context)
    for node in (camera.node, receiver.node):
        executor.add_node(node)
    try:
        start = time.monotonic()
        while time.monotonic() - start < args.warmup_s:
            executor.spin_once(timeout_sec=0.01)
        sent_before = camera.sent
        receiver.measuring = True
        print("MEASURING", flush=True)
        measure_start = time.monotonic()
        while time.monotonic() - measure_start < args.seconds:
            executor.spin_once(timeout_sec=0.005)
        elapsed = time.monotonic() - measure_start
        receiver.measuring = False
        print(json.dumps({"latencies_ms": receiver.latencies_ms,
                          "sent": camera.sent - sent_before, "elapsed": elapsed}), flush=True)
    finally:
        for node in (camera.node, receiver.node):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown(timeout_sec=2.0)
        context.try_shutdown()
    return 0


def _detector(args, context, path) -> DetectorNode:
    overrides = {"model_path": str(path), "max_rate_hz": args.max_rate_hz, "use_camera_info": False}
    if args.threads is not None:
        overrides["num_threads"] = args.threads
    if args.backend is not None:
        overrides["backend"] = args.backend
    return DetectorNode(
        context=context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()]
    )


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if not args.default_dds:  # as the detector executable does (node/dds.py); the cameras
        use_large_image_profile()  # inherit it, as drivers launched beside the node should
    if args.role == "cameras":
        return cameras_main(args)
    workdir = Path(tempfile.mkdtemp(prefix="node-latency-"))
    path, model_name = model_path(args, workdir)
    separate = args.cameras_in == "process"
    pairs = None if separate else render_pairs(args)
    context = Context()
    rclpy.init(context=context, domain_id=args.domain_id)
    detector = _detector(args, context, path)
    if not detector.autostart():
        print("the detector did not activate", file=sys.stderr)
        return 1
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(detector)
    child = None
    lines: list[str] = []
    if separate:
        child = subprocess.Popen(
            [sys.executable, __file__, "--role", "cameras", *(argv or sys.argv[1:]),
             "--domain-id", str(args.domain_id)],
            stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        reader = threading.Thread(target=lambda: lines.extend(child.stdout), daemon=True)
        reader.start()
    else:
        camera, receiver = Camera(context, pairs, args.rate_hz), Receiver(context)
        executor.add_node(camera.node)
        executor.add_node(receiver.node)
    try:
        start = time.monotonic()
        if separate:  # the cameras render their scenes, then warm up: wait for their signal
            while "MEASURING\n" not in lines:
                executor.spin_once(timeout_sec=0.01)
                if child.poll() is not None:
                    print("the camera process ended early", file=sys.stderr)
                    return 1
        else:
            while time.monotonic() - start < args.warmup_s:
                executor.spin_once(timeout_sec=0.01)
            sent_before = camera.sent
            receiver.measuring = True
        before = counters(detector)
        measure_start = time.monotonic()
        next_report = measure_start + 1.0
        while (now := time.monotonic()) - measure_start < args.seconds:
            executor.spin_once(timeout_sec=0.005)
            if now >= next_report:
                next_report += 1.0
                c = counters(detector)
                print(
                    f"t={now - measure_start:5.1f} s  "
                    f"processed={c['pairs_processed'] - before['pairs_processed']}  "
                    f"dropped={c['dropped_pairs'] - before['dropped_pairs']}",
                    flush=True,
                )
        after = counters(detector)
        if separate:
            while child.poll() is None or len(lines) < 2:  # the child's JSON line
                executor.spin_once(timeout_sec=0.01)
                if child.poll() is not None and len(lines) < 2:
                    time.sleep(0.1)
                    if len(lines) < 2:
                        break
            report = json.loads(lines[-1])
            latencies, sent, elapsed = report["latencies_ms"], report["sent"], report["elapsed"]
        else:
            elapsed = time.monotonic() - measure_start
            receiver.measuring = False
            latencies, sent = receiver.latencies_ms, camera.sent - sent_before
        snapshot = detector.snapshot()
        processing = snapshot.processing_ms  # the last 200 pairs
        backend = {"backend": getattr(snapshot, "backend", None),
                   "threads": getattr(snapshot, "threads", None),
                   "timings_ms": getattr(snapshot, "backend_timings_ms", None)}  # fmt: skip
    finally:
        for node in executor.get_nodes():
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown(timeout_sec=2.0)
        context.try_shutdown()
        if child is not None and child.poll() is None:
            child.terminate()
    lat = np.array(latencies) if latencies else np.array([np.nan])
    snapshot_delta = {k: after[k] - before[k] for k in after}
    result = {
        "pair_rate_hz": round(len(latencies) / elapsed, 2),
        "p50_ms": round(float(np.percentile(lat, 50)), 1),
        "p99_ms": round(float(np.percentile(lat, 99)), 1),
        "max_ms": round(float(np.max(lat)), 1),
        "dropped_pairs": snapshot_delta["dropped_pairs"],
        "frames_in": snapshot_delta["frames_in"],
        "pairs_sent": sent,
        "pairs_processed": snapshot_delta["pairs_processed"],
        "unpaired_frames": snapshot_delta["unpaired_frames"],
        "processing_p50_ms": round(processing[0], 1),
        "processing_p99_ms": round(processing[1], 1),
        "seconds": round(elapsed, 1),
        "rate_hz": args.rate_hz,
        "max_rate_hz": args.max_rate_hz,
        "size": [args.width, args.height],
        "threads": backend["threads"],
        "backend": backend["backend"],
        "backend_timings_ms": backend["timings_ms"],
        "cameras_in": args.cameras_in,
        "dds_profile": os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE", "Fast DDS defaults"),
        "model": model_name,
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
