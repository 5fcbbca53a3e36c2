"""Ranging accuracy on a stereo bag with ground truth: range error, match precision and recall.

The bag is read as replay reads it (:mod:`.frames`); each pair is detected once and matched and
ranged by every matcher (``iou``, the thesis's, and ``epipolar``) with the same
:class:`StereoPipeline` code the node runs. Baseline and tilt-sensor noise come from the
ground truth's rig. Each matched object of an equipment or person class is scored against the
frame's true objects (formation matches are regions, not points, and are only counted):

* it is **correct** when one true object's visible box has IoU >= 0.5 with the left box in the
  left view and with the right box in the right view, its class is the match's class, and no
  earlier match of the pair took that object;
* ``match_precision`` = correct / matches; ``match_recall`` = correct matches of objects that
  are visible (not difficult) in both views / such objects;
* ``median_range_error_pct`` = median over correct matches with a valid range of
  ``100 |S - S_true| / S_true``, ``S_true`` the true range from the baseline mid-point in the
  triangulation plane.

``dragline ranging-accuracy [--bag DIR]`` prints the figures as one JSON line; the default bag
is the committed sample and the default model the bundled DragNet.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dragline_perception.bags.errors import BagError
from dragline_perception.bags.frames import BagTopics, PairSettings, StereoPairs
from dragline_perception.bags.ground_truth import FrameTruth, read_ground_truth
from dragline_perception.bags.reading import BagReader
from dragline_perception.bags.sample import SAMPLE_BAG
from dragline_perception.config import MATCHERS, PipelineConfig
from dragline_perception.core.boxes import pairwise_iou
from dragline_perception.data.synthetic_layout import FORMATION_CLASS_IDS
from dragline_perception.pipeline import (
    StereoFrame,
    StereoPipeline,
    StereoResult,
    build_pipeline,
)

__all__ = ["MatchVerdict", "MatcherTally", "evaluate_ranging", "main", "score_pair"]

MIN_IOU = 0.5


@dataclass(frozen=True)
class MatchVerdict:
    """One matched object scored: the true object it is (or None) and its range error (%)."""

    object_id: int | None
    correct: bool
    range_error_pct: float | None


@dataclass
class MatcherTally:
    """Running counts of one matcher; :meth:`report` gives the figures."""

    matches: int = 0
    correct: int = 0
    formation_matches: int = 0
    visible_objects: int = 0
    recalled: int = 0
    errors_pct: list[float] = field(default_factory=list)
    by_phase: dict[str, list[int]] = field(default_factory=lambda: defaultdict(lambda: [0, 0]))

    def report(self) -> dict[str, Any]:
        errors = np.asarray(self.errors_pct, dtype=np.float64)
        return {
            "median_range_error_pct": _number(np.median(errors)) if errors.size else None,
            "p90_range_error_pct": _number(np.percentile(errors, 90)) if errors.size else None,
            "match_precision": _ratio(self.correct, self.matches),
            "match_recall": _ratio(self.recalled, self.visible_objects),
            "matches": self.matches,
            "correct": self.correct,
            "ranged_correct": int(errors.size),
            "visible_objects": self.visible_objects,
            "formation_matches_ignored": self.formation_matches,
            "recall_by_phase": {
                phase: _ratio(hit, total) for phase, (hit, total) in self.by_phase.items()
            },
        }


def _number(value: float) -> float:
    return round(float(value), 6)


def _ratio(numerator: int, denominator: int) -> float | None:
    return round(numerator / denominator, 6) if denominator else None


def score_pair(truth: FrameTruth, result: StereoResult) -> list[MatchVerdict | None]:
    """A verdict per ``result.objects`` entry (None for a formation-class match)."""
    candidates = [o for o in truth.objects if o.left and o.right]
    candidates = [o for o in candidates if o.left.visible_box and o.right.visible_box]
    left_true = np.array([o.left.visible_box for o in candidates]).reshape(-1, 4)
    right_true = np.array([o.right.visible_box for o in candidates]).reshape(-1, 4)
    taken: set[int] = set()
    verdicts: list[MatchVerdict | None] = []
    for obj in result.objects:
        if obj.class_id in FORMATION_CLASS_IDS:
            verdicts.append(None)
            continue
        left_iou = pairwise_iou(result.left.boxes[[obj.left_index]], left_true)[0]
        right_iou = pairwise_iou(result.right.boxes[[obj.right_index]], right_true)[0]
        overlap = np.where((left_iou >= MIN_IOU) & (right_iou >= MIN_IOU),
                           np.minimum(left_iou, right_iou), -1.0)
        best = int(np.argmax(overlap)) if overlap.size else -1
        if best < 0 or overlap[best] < 0:
            verdicts.append(MatchVerdict(None, False, None))
            continue
        true = candidates[best]
        correct = true.class_id == obj.class_id and true.object_id not in taken
        error = None
        if correct:
            taken.add(true.object_id)
            if obj.range.valid:
                error = 100.0 * abs(obj.range.range_m - true.range_m) / true.range_m
        verdicts.append(MatchVerdict(true.object_id, correct, error))
    return verdicts


def _tally(tally: MatcherTally, truth: FrameTruth, result: StereoResult) -> None:
    verdicts = score_pair(truth, result)
    correct_ids = {v.object_id for v in verdicts if v is not None and v.correct}
    for verdict in verdicts:
        if verdict is None:
            tally.formation_matches += 1
            continue
        tally.matches += 1
        tally.correct += verdict.correct
        if verdict.range_error_pct is not None:
            tally.errors_pct.append(verdict.range_error_pct)
    phase = tally.by_phase[truth.phase]
    for obj in truth.objects:
        if obj.visible_in_both:
            hit = obj.object_id in correct_ids
            tally.visible_objects += 1
            tally.recalled += hit
            phase[0] += hit
            phase[1] += 1


def _result(pipeline: StereoPipeline, frame: StereoFrame, detections: Sequence[Any]):
    result = StereoResult(
        frame.stamp_ns,
        detections[0],
        detections[1],
        (frame.left_image.shape[1], frame.left_image.shape[0]),
        (frame.right_image.shape[1], frame.right_image.shape[0]),
        [],
    )
    pipeline.match_and_range(frame, result)
    return result


def evaluate_ranging(
    bag: str | Path,
    detector: Any,
    *,
    matchers: Iterable[str] = MATCHERS,
    config: PipelineConfig | None = None,
    topics: BagTopics | None = None,
    pair_settings: PairSettings | None = None,
) -> dict[str, Any]:
    """The accuracy figures of ``detector`` on a bag with ``ground_truth.json`` (a dict).

    ``config`` gives thresholds; its baseline and tilt sigma are replaced by the ground
    truth's rig. ``detector`` is loaded once and shared by the matchers' pipelines. Raises
    :class:`BagError` for a damaged bag or a missing ground truth.
    """
    bag = Path(bag)
    truth = read_ground_truth(bag)
    by_stamp = truth.by_left_stamp()
    base = replace(
        config or PipelineConfig(),
        baseline_m=truth.rig.baseline_m,
        angle_sigma_rad=max(truth.rig.tilt_noise_rad, 1e-6),
    )
    pipelines = {m: build_pipeline(replace(base, matcher=m), detector) for m in matchers}
    tallies = {m: MatcherTally() for m in pipelines}
    pairs_read = unmatched_stamps = 0
    with BagReader(bag) as reader:
        pairs = StereoPairs(reader, topics, pair_settings)
        for pair in pairs:
            pairs_read += 1
            frame_truth = by_stamp.get(pair.frame.stamp_ns)
            if frame_truth is None:
                unmatched_stamps += 1
                continue
            first = next(iter(pipelines.values()))
            detections = first.detect([pair.frame.left_image, pair.frame.right_image])
            for name, pipeline in pipelines.items():
                _tally(tallies[name], frame_truth, _result(pipeline, pair.frame, detections))
    return {
        "bag": str(bag),
        "pairs": pairs_read,
        "pairs_without_truth": unmatched_stamps,
        "dropped": dict(pairs.dropped),
        "baseline_m": base.baseline_m,
        "score_threshold": base.score_threshold,
        "matchers": {name: tally.report() for name, tally in tallies.items()},
    }


def main(argv: list[str] | None = None) -> int:
    """``dragline ranging-accuracy``: the ranging accuracy figures as one JSON line."""
    from dragline_perception.bags.replay import add_pipeline_arguments, pipeline_config
    from dragline_perception.detection.detector import load_detector
    from dragline_perception.errors import PerceptionError

    parser = argparse.ArgumentParser(
        prog="dragline ranging-accuracy",
        description="Run the stereo pipeline with both matchers on a bag with ground truth and "
        "print median_range_error_pct, match_precision and match_recall per matcher (JSON).",
    )
    parser.add_argument("--bag", type=Path, default=SAMPLE_BAG,
                        help="bag folder with ground_truth.json (default: the committed sample)")
    add_pipeline_arguments(parser)
    args = parser.parse_args(argv)
    try:
        config = pipeline_config(args)
        report = evaluate_ranging(args.bag, load_detector(config), config=config)
    except (BagError, PerceptionError, ValueError) as err:
        parser.exit(1, f"dragline ranging-accuracy: error: {err}\n")
    report["model"] = str(args.model) if args.model else "bundled"
    print(json.dumps(report, allow_nan=False))
    return 0
