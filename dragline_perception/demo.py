"""``dragline demo``: the main job on its embedded defaults.

1. **Perception**: the committed stereo sample bag (one dragline cycle, 100 image pairs, with
   ground truth) is played over real DDS to the ``detector`` node running the bundled DragNet;
   the demo listens to the node's matched-object topic and prints each ranged object beside
   its true range, then the median error.
2. **Simulation**: the ``dragline sim-demo`` command (a bed deposited under gravity and a
   blade dragged through it), found through the ``dragline.commands`` entry points like any
   other subcommand, so this module does not import the simulation package.

Discovery is kept on this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless set).
"""

from __future__ import annotations

import argparse
import json
import os
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dragline_perception.core.boxes import pairwise_iou

if TYPE_CHECKING:
    from dragline_perception.results import MatchedObject, MatchedObjectArray

__all__ = ["SAMPLE_BAG", "main", "stereo_demo"]

SAMPLE_BAG = Path(__file__).resolve().parent / "sample_data" / "stereo_cycle"


def true_range(truth_frame: dict, obj: MatchedObject, width: int, height: int) -> float | None:
    """The true range of the ground-truth object a matched object's left box overlaps most."""
    left = obj.left
    box = [left.xmin * width, left.ymin * height, left.xmax * width, left.ymax * height]
    best, best_iou = None, 0.5
    for candidate in truth_frame["objects"]:
        view = candidate.get("left")
        if view is None or candidate["class_id"] != obj.class_id:
            continue
        overlap = pairwise_iou(np.array([box]), np.array([view["visible_box"]]))[0, 0]
        if overlap >= best_iou:
            best, best_iou = candidate["range_m"], overlap
    return best


def stereo_demo(bag: Path = SAMPLE_BAG, rate: float = 1.0, matcher: str = "epipolar") -> dict:
    """Play ``bag`` to a live detector node; returns the comparison with ground truth."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from visualization_msgs.msg import MarkerArray

    from dragline_perception.bags.reading import bag_custom_data
    from dragline_perception.node.bag_player import BagPlayer
    from dragline_perception.node.detector import DetectorNode
    from dragline_perception.node.live_messages import matched_array_from_markers

    truth = json.loads((bag / "ground_truth.json").read_text())
    frames = {f["left_stamp_ns"]: f for f in truth["frames"]}
    width, height = truth["rig"]["width"], truth["rig"]["height"]
    baseline = float(bag_custom_data(bag).get("dragline_perception.baseline_m", 10.0))
    compressed = truth["bag"]["images"] != "raw"
    context = Context()
    rclpy.init(context=context)
    received: list[MatchedObjectArray] = []
    executor = MultiThreadedExecutor(num_threads=3, context=context)
    nodes = []
    try:
        detector = DetectorNode(
            context=context,
            parameter_overrides=[
                Parameter("image_transport", value="compressed" if compressed else "raw"),
                Parameter("baseline_m", value=baseline),
                Parameter("matcher", value=matcher),
            ],
        )
        nodes.append(detector)
        if not detector.autostart():
            raise RuntimeError("the detector node did not activate (see its log above)")
        listener = Node("demo_listener", context=context)
        nodes.append(listener)
        listener.create_subscription(
            MarkerArray,
            "/detector/matched_objects",
            lambda msg: received.append(matched_array_from_markers(msg)),
            50,
        )
        player = BagPlayer(bag, rate=rate, context=context)
        nodes.append(player)
        for node in nodes:
            executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        time.sleep(1.5)  # discovery
        started = time.monotonic()
        published = player.play()
        time.sleep(2.0)  # the last pairs through the worker
        seconds = time.monotonic() - started
    finally:
        executor.shutdown(timeout_sec=2.0)
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()
    rows = []
    for array in received:
        frame = frames.get(array.header.stamp_ns)
        for obj in array.objects:
            true = true_range(frame, obj, width, height) if frame else None
            rows.append((frame["phase"] if frame else "?", obj.label, obj.range_m, true))
    errors = [
        abs(measured - true) / true * 100
        for _, _, measured, true in rows
        if true is not None and measured == measured
    ]
    return {
        "messages_published": published,
        "pairs": len(truth["frames"]),
        "matched_arrays_received": len(received),
        "ranged_objects": len(rows),
        "with_truth": len(errors),
        "median_range_error_pct": float(np.median(errors)) if errors else None,
        "seconds": round(seconds, 1),
        "rows": rows,
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="dragline demo",
        description="The main job on its embedded defaults: the detector node fed the stereo "
        "sample bag over DDS (ranges against ground truth), then the DEM blade-drag demo.",
    )
    parser.add_argument("--bag", default=str(SAMPLE_BAG), help="stereo bag with ground truth")
    parser.add_argument("--rate", type=float, default=1.0, help="bag playback speed (1.0)")
    parser.add_argument("--matcher", choices=("iou", "epipolar"), default="epipolar")
    parser.add_argument("--skip-sim", action="store_true", help="perception part only")
    parser.add_argument("--skip-perception", action="store_true", help="DEM part only")
    args, sim_args = parser.parse_known_args(argv)
    if not args.skip_perception:
        print(f"[demo] playing {args.bag} to the detector node over DDS ...", flush=True)
        summary = stereo_demo(Path(args.bag), args.rate, args.matcher)
        print(f"[demo] {'phase':16s} {'object':16s} {'range m':>9s} {'true m':>9s} {'err %':>6s}")
        for phase, label, measured, true in summary["rows"][:: max(1, len(summary["rows"]) // 15)]:
            err = f"{abs(measured - true) / true * 100:6.2f}" if true else "     -"
            true_text = f"{true:9.1f}" if true else "        -"
            print(f"[demo] {phase:16s} {label:16s} {measured:9.1f} {true_text} {err}")
        summary.pop("rows")
        print(f"[demo] perception: {json.dumps(summary)}", flush=True)
    if not args.skip_sim:
        from dragline_perception.cli import SubcommandUnavailable, load_subcommand

        try:
            sim_demo = load_subcommand("sim-demo")
        except (KeyError, SubcommandUnavailable) as err:
            print(f"[demo] the DEM part is not available: {err}", flush=True)
            return 1
        return sim_demo(sim_args)
    return 0
