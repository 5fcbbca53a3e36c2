"""Bag replay: a stereo bag through the pipeline the node runs, results to an MCAP bag.

:func:`replay` reads a rosbag2 (MCAP or sqlite3) with rosbags' AnyReader, pairs the views and
attaches tilts and intrinsics as the node does (:mod:`.frames`), runs
:meth:`StereoPipeline.process` on each pair and writes a rosbag2 folder with MCAP storage
(rosbags' writer, the package's ``msg/`` types registered in a ROS2_JAZZY typestore):

* ``/dragline/left/detections``, ``/dragline/right/detections``
  (``dragline_perception/msg/DetectionArray``): stamp and frame id of that camera's image;
* ``/dragline/matched_objects`` (``dragline_perception/msg/MatchedObjectArray``): stamp of the
  left image (the pair's), frame id ``frame_id`` (the stereo rig's).

Each message's log time is its header stamp. Messages are built from the
:mod:`dragline_perception.results` dataclasses (:func:`pair_records`), the results the node
publishes for the same pair. Images are decoded by the node's decoder
(:func:`dragline_perception.images.decode_image`). Bad frames (unknown encoding, wrong size, a
compressed image that is empty or does not decode) and bad tilts are skipped and counted by
reason: one damaged frame costs its pair, not the replay.

Nothing stops a replay without keeping what it did. A truncated or corrupt input, SIGINT or
SIGTERM (taken between input messages, never
inside a write) and any other exception all close the output as a complete, indexed MCAP
holding every pair processed before, then :class:`BagError` (:class:`ReplayInterrupted` for a
signal) says why, how far it got (pairs, the last pair's stamp, the input message) and where
the output is. ``resume=True`` (``--resume``) continues such an output after its last complete
pair; a replay that stops before its first pair removes the output it created.

The input side (signals, decoding) is :mod:`.replay_input`, the output side (the results
bag, reading it back, swapping a rebuilt one in) :mod:`.replay_output`.
"""

from __future__ import annotations

import argparse
import math
import shutil
import signal
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import StoragePlugin, Writer
from tqdm import tqdm

from dragline_perception import interfaces
from dragline_perception.bags.errors import BagError, ReplayInterrupted
from dragline_perception.bags.frames import BagTopics, FramePair, PairSettings, StereoPairs
from dragline_perception.bags.reading import BASELINE_KEY, BagReader, bag_custom_data
from dragline_perception.bags.replay_input import DecodingReader, Signalled, StopSignals
from dragline_perception.bags.replay_output import (
    OUTPUT_TOPICS,
    PairRecords,
    ResultsOutput,
    first_missing,
    kept_pairs,
    swap_in,
)
from dragline_perception.config import BACKENDS, DEVICES, MATCHERS, PipelineConfig
from dragline_perception.pipeline import StereoPipeline, StereoResult, build_pipeline
from dragline_perception.results import DetectionArray, MatchedObjectArray

__all__ = [
    "OUTPUT_TOPICS",
    "RIG_FRAME_ID",
    "ReplaySummary",
    "kept_pairs",
    "main",
    "output_folder",
    "pair_records",
    "replay",
]

RIG_FRAME_ID = "stereo_rig"



@dataclass
class ReplaySummary:
    """What a replay did. Counts of pairs, detections and matched objects; wall seconds.

    ``dropped``: reason -> pairs (or unpaired images) skipped; ``notes``: reason -> pairs
    ranged without intrinsics; ``rejected``: the pipeline's reason -> matches not ranged.
    ``resumed``: pairs kept from an earlier, stopped run (counted in ``pairs``);
    ``last_stamp_ns``: stamp of the last pair written. ``complete`` is False when the replay
    stopped early (``error`` says why).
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
    resumed: int = 0
    last_stamp_ns: int | None = None
    complete: bool = True
    error: str | None = None

    def lines(self) -> list[str]:
        """The printed summary."""
        rate = self.pairs / self.seconds if self.seconds > 0 else 0.0
        dropped = ", ".join(f"{k} {v}" for k, v in sorted(self.dropped.items())) or "none"
        out = [
            f"input    {self.input} ({self.messages_read} messages read)",
            f"output   {self.output_mcap}",
            f"pairs    {self.pairs} in {self.seconds:.1f} s ({rate:.1f} pairs/s)"
            + (f", {self.resumed} kept from the earlier run" if self.resumed else ""),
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
) -> PairRecords:
    """``{"left", "right", "matched"}`` results of one processed pair, as replay writes them."""
    frame = pair.frame
    return {
        "left": DetectionArray.from_detections(
            result.left, result.left_size, "left", frame.stamp_ns, pair.left_frame_id, class_names
        ),
        "matched": MatchedObjectArray.from_result(result, frame_id, class_names),
        "right": DetectionArray.from_detections(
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
    resume: bool = False,
) -> ReplaySummary:
    """Replay ``input_bag`` through ``pipeline`` into the results folder ``output``.

    Args:
        input_bag: a rosbag2 folder (MCAP or sqlite3) or an ``.mcap`` file.
        output: results bag folder to create (see :func:`output_folder`).
        pipeline: the :class:`StereoPipeline` (its config gives baseline and matcher).
        topics, pair_settings: input topics and pairing rules (:mod:`.frames`).
        frame_id: frame id of the matched objects (the stereo rig).
        progress: show a tqdm progress bar (on stderr).
        on_result: called with each processed pair and its result (for tests and tools).
        resume: ``output`` may exist: keep its complete pairs (:func:`kept_pairs`) and go on
            after them. The bag is rebuilt beside it and swapped in when closed.

    Returns:
        The summary. Whatever stops a replay (damage in the input, an image that does not
        decode, SIGINT or SIGTERM, any other exception) closes the output as a complete MCAP
        of every pair processed before it, then raises :class:`BagError` (with ``summary``;
        :class:`ReplayInterrupted` for a signal) saying how far it got. A new output that
        got no pair is removed instead. An input that cannot be opened at all, and an
        existing output without ``resume``, raise before anything is written.
    """
    start = time.perf_counter()
    folder = output_folder(output)
    existed = folder.exists()
    if existed and not resume:
        raise BagError(
            f"{folder} exists already; rerun with --resume to continue it, or remove it or "
            "choose another --out"
        )
    summary = ReplaySummary(Path(input_bag), folder, folder / f"{folder.name}.mcap")
    if existed and not summary.output_mcap.is_file():
        raise BagError(
            f"cannot resume: {folder} holds no {summary.output_mcap.name}, so it is not the "
            "output of a replay; remove it or choose another --out"
        )
    kept = kept_pairs(summary.output_mcap) if existed else []
    topics = topics or BagTopics()
    typestore = interfaces.register()
    rejected: Counter[str] = Counter()
    stopped: BaseException | None = None
    scratch = folder.parent / f".{folder.name}.resume.tmp"
    target = scratch / folder.name if existed else folder
    created = first_missing(target)
    try:
        with StopSignals() as signals, BagReader(input_bag) as reader:
            if existed:
                shutil.rmtree(scratch, ignore_errors=True)
            pairs = StereoPairs(
                DecodingReader(reader, topics, typestore, signals), topics, pair_settings
            )
            bar = tqdm(total=pairs.expected_pairs(), unit="pair", desc="replay",
                       disable=not progress)
            with Writer(target, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
                out = ResultsOutput(writer, typestore)
                for records in kept:
                    out.write(records)
                    _count_records(summary, records)
                summary.resumed = len(kept)
                try:
                    _run(pairs, pipeline, out, kept, summary, rejected, frame_id, on_result,
                         bar)
                except (Exception, KeyboardInterrupt) as err:  # the output is closed first
                    stopped = err
                finally:
                    bar.close()
            summary.dropped, summary.notes = dict(pairs.dropped), dict(pairs.notes)
            summary.messages_read = reader.messages_read
            if isinstance(stopped, Signalled | KeyboardInterrupt):
                stopped = signals.received or ("SIGINT", int(signal.SIGINT))
        if existed:
            swap_in(target, folder)
    except BaseException:
        if not existed and created.exists():
            shutil.rmtree(created)  # a failed start removes what it created, nothing else
        raise
    finally:
        if existed:
            shutil.rmtree(scratch, ignore_errors=True)
    summary.rejected = dict(rejected)
    summary.seconds = time.perf_counter() - start
    if stopped is None:
        return summary
    left = existed or summary.pairs > 0
    if not left and created.exists():
        shutil.rmtree(created)  # a failed start: nothing done, nothing left to block a rerun
    raise _stopped_error(stopped, summary, left)


def _run(
    pairs: StereoPairs,
    pipeline: StereoPipeline,
    out: ResultsOutput,
    kept: list[PairRecords],
    summary: ReplaySummary,
    rejected: Counter[str],
    frame_id: str,
    on_result: Callable[[FramePair, StereoResult], None] | None,
    bar: Any,
) -> None:
    """Every pair after the kept ones through the pipeline into ``out``."""
    for index, pair in enumerate(pairs):
        if index < len(kept):  # done before: check it is the same pair, and skip it
            done = kept[index]["left"].header.stamp_ns
            if pair.frame.stamp_ns != done:
                raise BagError(
                    f"cannot resume: pair {index + 1} of the input is stamped "
                    f"{pair.frame.stamp_ns} ns but the output's is {done} ns; the output was "
                    "made from another bag or with other pairing settings"
                )
        else:
            result = pipeline.process(pair.frame)
            out.write(pair_records(pair, result, pipeline.class_names, frame_id))
            _count(summary, result, rejected)
            if on_result is not None:
                on_result(pair, result)
        summary.last_stamp_ns = pair.frame.stamp_ns
        bar.update(1)


def _stopped_error(
    stopped: BaseException | tuple[str, int], summary: ReplaySummary, left: bool
) -> BagError:
    """The one-line error of a replay that stopped early: why, how far, what is left."""
    where = (
        f"after {summary.pairs} pairs (the last stamped {summary.last_stamp_ns} ns), at input "
        f"message {summary.messages_read}"
        if summary.pairs
        else f"before its first pair, at input message {summary.messages_read}"
    )
    kept = (
        f"the output {summary.output_mcap} is a complete MCAP with the {summary.pairs} pairs "
        "processed before it"
        if left
        else "nothing was written and no output is left"
    )
    summary.complete = False
    fields = {"messages_read": summary.messages_read, "last_stamp_ns": summary.last_stamp_ns,
              "summary": summary}
    if isinstance(stopped, tuple):
        name, number = stopped
        summary.error = f"interrupted by {name}"
        hint = "; rerun with --resume to continue" if left else ""
        return ReplayInterrupted(
            f"replay interrupted by {name} {where}; {kept}{hint}",
            signal_name=name, signal_number=number, **fields,
        )
    if isinstance(stopped, BagError):
        summary.error = str(stopped)
        error = BagError(f"replay stopped ({stopped}) {where}; {kept}", **fields)
    else:
        summary.error = f"{type(stopped).__name__}: {stopped}"
        error = BagError(f"replay stopped by an error ({summary.error}) {where}; {kept}", **fields)
    error.__cause__ = stopped
    return error


def _count_records(summary: ReplaySummary, records: PairRecords) -> None:
    """Count a pair kept from an earlier run, from its results."""
    left, right, matched = records["left"], records["right"], records["matched"]
    summary.pairs += 1
    summary.detections_left += len(left.detections)
    summary.detections_right += len(right.detections)
    summary.matches += len(matched.objects)
    summary.ranged += sum(1 for obj in matched.objects if math.isfinite(obj.range_m))
    summary.last_stamp_ns = left.header.stamp_ns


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
    """The :class:`PipelineConfig` options shared by ``replay`` and ``ranging-accuracy``."""
    default = PipelineConfig()
    parser.add_argument("--model", type=Path, default=None,
                        help="DragNet checkpoint (default: the bundled models/dragnet.pt)")
    # offline, results must not depend on which backend won a timing race at start-up
    # (backends agree to float rounding, not bitwise): eager unless asked; the node's default
    # is auto
    parser.add_argument("--backend", choices=BACKENDS, default="eager",
                        help="inference backend (default eager, reproducible; auto: the fastest "
                        "measured at start, as the node does)")
    parser.add_argument("--device", choices=DEVICES, default=default.device)
    parser.add_argument("--threads", type=int, default=default.num_threads,
                        help="torch / OpenCV CPU threads (default 0: all cores but one)")
    parser.add_argument("--input-size", type=int, default=default.input_size,
                        help="network input side, pixels (default 0: the checkpoint's)")
    parser.add_argument("--score-calibration", default=default.score_calibration,
                        help="per-class score calibration: 'card' (the model card's; its "
                        "calibrated safety point is a --score-threshold on these scores) or a "
                        "JSON file (default: raw scores)")
    parser.add_argument("--score-threshold", type=float, default=default.score_threshold)
    parser.add_argument("--iou-threshold", type=float, default=default.iou_threshold)


def pipeline_config(args: argparse.Namespace, **fields: Any) -> PipelineConfig:
    """The :class:`PipelineConfig` of the :func:`add_pipeline_arguments` options, with
    ``fields`` (matcher, baseline_m, ...) on top. Raises ConfigError (a ValueError)."""
    return PipelineConfig(
        model_path=str(args.model or ""),
        backend=args.backend,
        device=args.device,
        num_threads=max(0, args.threads),
        input_size=args.input_size,
        score_calibration=args.score_calibration,
        score_threshold=args.score_threshold,
        iou_threshold=args.iou_threshold,
        **fields,
    )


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
                        f"{BASELINE_KEY}, else {PipelineConfig.baseline_m})")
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
    parser.add_argument("--resume", action="store_true",
                        help="continue an output left by a stopped replay after its last "
                        "complete pair (same input and options)")
    args = parser.parse_args(argv)
    from dragline_perception.errors import PerceptionError

    baseline = args.baseline if args.baseline is not None else default_baseline(args.input)
    try:
        config = pipeline_config(
            args, baseline_m=baseline or PipelineConfig.baseline_m, matcher=args.matcher
        )
        pipeline = build_pipeline(config)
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
            resume=args.resume,
        )
    except BagError as err:
        if err.summary is not None:
            print("\n".join(err.summary.lines()), flush=True)
        status = 128 + err.signal_number if isinstance(err, ReplayInterrupted) else 1
        parser.exit(status, f"dragline replay: error: {err}\n")
    except (PerceptionError, ValueError) as err:
        parser.exit(1, f"dragline replay: error: {err}\n")
    backend = getattr(pipeline.detector, "backend", config.backend)
    print(f"baseline {config.baseline_m} m, matcher {config.matcher}, backend {backend}")
    print("\n".join(summary.lines()))
    return 0
