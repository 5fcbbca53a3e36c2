"""Bag replay: a stereo bag through the pipeline the node runs, results to an MCAP bag.

:func:`replay` reads a rosbag2 (MCAP or sqlite3) with rosbags' AnyReader, pairs the views and
attaches tilts and intrinsics as the node does (:mod:`.frames`), runs
:meth:`StereoPipeline.process` on each pair and writes a rosbag2 folder with MCAP storage
(rosbags' writer, the package's ``msg/`` types registered in a ROS2_JAZZY typestore):

* ``/dragline/left/detections``, ``/dragline/right/detections``
  (``dragline_perception/msg/DetectionArray``): stamp and frame id of that camera's image;
* ``/dragline/matched_objects`` (``dragline_perception/msg/MatchedObjectArray``): stamp of the
  left image (the pair's), frame id ``frame_id`` (the stereo rig's).

Each message's log time is its header stamp. Messages are built from
:mod:`dragline_perception.results` records (:func:`pair_records`), the records the node
publishes for the same pair. Bad frames are skipped and counted by reason. A truncated or
corrupt input stops the replay at the damage: the output is closed as a complete, indexed MCAP
holding every pair processed before it, then :class:`BagError` says where it stopped and how
much was written.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import StoragePlugin, Writer
from tqdm import tqdm

from dragline_perception import interfaces
from dragline_perception.bags import convert
from dragline_perception.bags.errors import BagError
from dragline_perception.bags.frames import BagTopics, FramePair, PairSettings, StereoPairs
from dragline_perception.bags.reading import BASELINE_KEY, BagReader, bag_custom_data
from dragline_perception.pipeline import MATCHERS, StereoPipeline, StereoResult, StereoSettings
from dragline_perception.results import detection_array_record, matched_array_record

__all__ = [
    "OUTPUT_TOPICS",
    "RIG_FRAME_ID",
    "ReplaySummary",
    "main",
    "output_folder",
    "pair_records",
    "replay",
]

OUTPUT_TOPICS = {
    "left": ("/dragline/left/detections", "dragline_perception/msg/DetectionArray"),
    "matched": ("/dragline/matched_objects", "dragline_perception/msg/MatchedObjectArray"),
    "right": ("/dragline/right/detections", "dragline_perception/msg/DetectionArray"),
}
RIG_FRAME_ID = "stereo_rig"

Record = dict[str, Any]


@dataclass
class ReplaySummary:
    """What a replay did. Counts of pairs, detections and matched objects; wall seconds.

    ``dropped``: reason -> pairs (or unpaired images) skipped; ``notes``: reason -> pairs
    ranged without intrinsics; ``rejected``: the pipeline's reason -> matches not ranged.
    ``complete`` is False when the input was damaged (``error`` says how).
    """

    input: Path
    output: Path
    output_mcap: Path
    pairs: int = 0
    detections_left: int = 0
    detections_right: int = 0
    matches: int = 0
    ranged: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    notes: dict[str, int] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)
    messages_read: int = 0
    seconds: float = 0.0
    complete: bool = True
    error: str | None = None

    def lines(self) -> list[str]:
        """The printed summary."""
        rate = self.pairs / self.seconds if self.seconds > 0 else 0.0
        dropped = ", ".join(f"{k} {v}" for k, v in sorted(self.dropped.items())) or "none"
        out = [
            f"input    {self.input} ({self.messages_read} messages read)",
            f"output   {self.output_mcap}",
            f"pairs    {self.pairs} in {self.seconds:.1f} s ({rate:.1f} pairs/s)",
            f"detected {self.detections_left} left, {self.detections_right} right",
            f"matched  {self.matches}, ranged {self.ranged}",
            f"dropped  {dropped}",
        ]
        if self.notes:
            out.append("notes    " + ", ".join(f"{k} {v}" for k, v in sorted(self.notes.items())))
        if self.rejected:
            out.append(
                "unranged " + ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items()))
            )
        if not self.complete:
            out.append(f"STOPPED  {self.error}")
        return out


def output_folder(output: str | Path) -> Path:
    """The results bag folder: ``output``, less a trailing ``.mcap`` (``run.mcap`` -> ``run``,
    whose MCAP file is ``run/run.mcap``)."""
    output = Path(output)
    return output.with_suffix("") if output.suffix == ".mcap" else output


def pair_records(
    pair: FramePair, result: StereoResult, class_names: Sequence[str], frame_id: str = RIG_FRAME_ID
) -> dict[str, Record]:
    """``{"left", "right", "matched"}`` records of one processed pair, as replay writes them."""
    frame = pair.frame
    return {
        "left": detection_array_record(
            result.left, result.left_size, "left", frame.stamp_ns, pair.left_frame_id, class_names
        ),
        "matched": matched_array_record(result, frame_id, class_names),
        "right": detection_array_record(
            result.right,
            result.right_size,
            "right",
            pair.right_stamp_ns,
            pair.right_frame_id,
            class_names,
        ),
    }


def replay(
    input_bag: str | Path,
    output: str | Path,
    pipeline: StereoPipeline,
    *,
    topics: BagTopics | None = None,
    pair_settings: PairSettings | None = None,
    frame_id: str = RIG_FRAME_ID,
    progress: bool = True,
    on_result: Callable[[FramePair, StereoResult], None] | None = None,
) -> ReplaySummary:
    """Replay ``input_bag`` through ``pipeline`` into the new results folder ``output``.

    Args:
        input_bag: a rosbag2 folder (MCAP or sqlite3) or an ``.mcap`` file.
        output: results bag folder to create (see :func:`output_folder`).
        pipeline: the :class:`StereoPipeline` (its settings give baseline and matcher).
        topics, pair_settings: input topics and pairing rules (:mod:`.frames`).
        frame_id: frame id of the matched objects (the stereo rig).
        progress: show a tqdm progress bar.
        on_result: called with each processed pair and its result (for tests and tools).

    Returns:
        The summary. Raises :class:`BagError` (with ``summary``) after writing a complete
        output when the input is damaged, and for an input that cannot be opened at all.
    """
    start = time.perf_counter()
    folder = output_folder(output)
    if folder.exists():
        raise BagError(f"{folder} exists already; remove it or choose another --out")
    summary = ReplaySummary(Path(input_bag), folder, folder / f"{folder.name}.mcap")
    typestore = interfaces.register()
    names = pipeline.class_names
    rejected: Counter[str] = Counter()
    damage: BagError | None = None
    with BagReader(input_bag) as reader:
        pairs = StereoPairs(reader, topics, pair_settings)
        bar = tqdm(total=pairs.expected_pairs(), unit="pair", desc="replay", disable=not progress)
        with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            connections = {
                key: writer.add_connection(topic, msgtype, typestore=typestore)
                for key, (topic, msgtype) in OUTPUT_TOPICS.items()
            }
            try:
                for pair in pairs:
                    result = pipeline.process(pair.frame)
                    for key, record in pair_records(pair, result, names, frame_id).items():
                        build = (
                            convert.matched_array_message
                            if key == "matched"
                            else convert.detection_array_message
                        )
                        msgtype = connections[key].msgtype
                        data = typestore.serialize_cdr(build(typestore, record), msgtype)
                        writer.write(connections[key], record["header"]["stamp_ns"], data)
                    _count(summary, result, rejected)
                    if on_result is not None:
                        on_result(pair, result)
                    bar.update(1)
            except BagError as err:
                damage = err
            finally:
                bar.close()
        summary.dropped, summary.notes = dict(pairs.dropped), dict(pairs.notes)
        summary.messages_read = reader.messages_read
    summary.rejected = dict(rejected)
    summary.seconds = time.perf_counter() - start
    if damage is not None:
        summary.complete, summary.error = False, str(damage)
        raise BagError(
            f"replay stopped at the damage ({damage}); the output {summary.output_mcap} is a "
            f"complete MCAP with the {summary.pairs} pairs processed before it",
            messages_read=damage.messages_read,
            last_stamp_ns=damage.last_stamp_ns,
            summary=summary,
        ) from damage
    return summary


def _count(summary: ReplaySummary, result: StereoResult, rejected: Counter[str]) -> None:
    summary.pairs += 1
    summary.detections_left += len(result.left)
    summary.detections_right += len(result.right)
    summary.matches += len(result.objects)
    summary.ranged += sum(1 for obj in result.objects if obj.range.valid)
    rejected.update(result.rejected)


def default_baseline(input_bag: str | Path) -> float | None:
    """The baseline (metres) a bag records in ``custom_data``, or None."""
    value = bag_custom_data(input_bag).get(BASELINE_KEY)
    try:
        return None if value is None else float(value)
    except ValueError:
        return None


def add_pipeline_arguments(parser: argparse.ArgumentParser) -> None:
    """The detector and pipeline options shared by ``replay`` and ``ranging-accuracy``."""
    parser.add_argument("--model", type=Path, default=None,
                        help="DragNet checkpoint (default: the bundled models/dragnet.pt)")
    parser.add_argument("--backend", choices=("eager", "torchscript", "opencv"), default="eager")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), default="cpu")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    parser.add_argument("--score-threshold", type=float, default=StereoSettings.score_threshold)
    parser.add_argument("--iou-threshold", type=float, default=StereoSettings.iou_threshold)


def load_detector(args: argparse.Namespace) -> Any:
    """The detector the options name; raises ModelFileError with the file's problem."""
    import torch

    from dragline_perception.detection.detector import BUNDLED_MODEL, Detector
    from dragline_perception.errors import ModelFileError

    torch.set_num_threads(max(1, args.threads))
    if args.model is None and not BUNDLED_MODEL.exists():
        raise ModelFileError(
            f"the bundled model {BUNDLED_MODEL} is not there (train it with 'dragline train', "
            "see dragline_perception/models/dragnet_bundled.toml) and no --model was given"
        )
    return Detector.from_file(args.model, args.backend, args.device)


def main(argv: list[str] | None = None) -> int:
    """``dragline replay``: replay a stereo bag through the pipeline into a results bag."""
    parser = argparse.ArgumentParser(
        prog="dragline replay",
        description="Replay a stereo rosbag2 (MCAP or sqlite3) through the detector node's "
        "pipeline and write the detections and ranged matches to an MCAP bag.",
    )
    parser.add_argument("input", type=Path, help="input rosbag2 folder or .mcap file")
    parser.add_argument("--out", required=True, type=Path,
                        help="results bag folder to create (a trailing .mcap is dropped: "
                        "run.mcap -> run/run.mcap)")
    parser.add_argument("--matcher", choices=MATCHERS, default="iou")
    parser.add_argument("--baseline", type=float, default=None,
                        help="metres (default: the bag's custom_data "
                        f"{BASELINE_KEY}, else {StereoSettings.baseline_m})")
    add_pipeline_arguments(parser)
    parser.add_argument("--slop", type=float, default=PairSettings.slop_s,
                        help="seconds between paired left/right stamps (default %(default)s)")
    parser.add_argument("--tilt-max-age", type=float, default=PairSettings.tilt_max_age_s,
                        help="seconds a tilt reading stays fresh (default %(default)s)")
    parser.add_argument("--no-camera-info", action="store_true",
                        help="ignore CameraInfo: range from the tilt angles alone (thesis)")
    parser.add_argument("--frame-id", default=RIG_FRAME_ID,
                        help="frame id of the matched objects (default %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    from dragline_perception.errors import PerceptionError

    baseline = args.baseline if args.baseline is not None else default_baseline(args.input)
    try:
        settings = StereoSettings(
            baseline_m=baseline or StereoSettings.baseline_m,
            score_threshold=args.score_threshold,
            iou_threshold=args.iou_threshold,
            matcher=args.matcher,
        )
        pipeline = StereoPipeline(load_detector(args), settings)
        summary = replay(
            args.input,
            args.out,
            pipeline,
            pair_settings=PairSettings(
                args.slop, tilt_max_age_s=args.tilt_max_age,
                use_camera_info=not args.no_camera_info,
            ),
            frame_id=args.frame_id,
            progress=not args.quiet,
        )
    except BagError as err:
        if err.summary is not None:
            print("\n".join(err.summary.lines()))
        parser.exit(1, f"dragline replay: error: {err}\n")
    except (PerceptionError, ValueError) as err:
        parser.exit(1, f"dragline replay: error: {err}\n")
    print(f"baseline {settings.baseline_m} m, matcher {settings.matcher}")
    print("\n".join(summary.lines()))
    return 0
