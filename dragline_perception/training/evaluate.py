"""``dragline evaluate``: score a DragNet model on a held-out set (thesis 4.5, Figure 4.16).

The held-out set is synthetic scenes whose seeds no training batch uses (stream
``HELD_OUT_STREAM`` of :func:`batches.scene_seed`), or a LabelImg VOC folder. Reported:
VOC mAP@0.5; the confusion matrix with its Undetected column, mean per-class accuracy (the
thesis's 82.6 %), detection rate (91.3 %), mean precision (80.9 %) and recall (91.3 %) at a
score threshold. Writes ``metrics.json``, ``confusion.png`` and ``class_metrics.png``.

VOC "difficult" objects (less than 40 % visible, or formations covering under 4 % of the
image: see :mod:`dragline_perception.data.synthetic`) are left out of every figure, as the VOC
protocol does; ``--count-difficult`` puts them back into the confusion matrix.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dragline_perception.data.annotations import ImageAnnotation
from dragline_sim.files import write_text

__all__ = ["THESIS_FIGURES", "evaluate_detector", "held_out_scenes", "main"]

#: Model 2 of the thesis on its 288 real test cases (4.5, Figure 4.16).
THESIS_FIGURES = {
    "mean_class_accuracy": 0.826,
    "detection_rate": 0.913,
    "mean_precision": 0.809,
    "mean_recall": 0.913,
}


#: score thresholds at which the detection rate is also reported (a safety system may trade
#: precision for it; the thesis's threshold is a 99 % detection rate)
OPERATING_POINTS = (0.05, 0.1, 0.2, 0.3, 0.5)
#: the thesis's safety threshold on the detection rate (Table 4.5)
SAFETY_DETECTION_RATE = 0.99
#: score thresholds searched for the safety operating point: 0.001 apart below 0.05 (where
#: calibrated scores put it), 0.01 apart from 0.05 to 0.5
SAFETY_THRESHOLD_GRID = (
    *(round(0.001 * k, 3) for k in range(1, 50)),
    *(round(0.01 * k, 2) for k in range(5, 51)),
)
#: IoU with an alarm's lead box at which a detection is taken as the same object, whatever
#: its class (:mod:`dragline_perception.evaluation.alarms`): the VOC rule's own 0.5, at which
#: a box would count as a detection of the object the lead box is on
ALARM_GROUP_IOU = 0.5


def operating_point(
    truth, detections, score_threshold: float, iou_threshold: float = 0.5,
    count_difficult: bool = False, class_names=None, alarm_group_iou: float | None = None,
) -> dict:
    """Detection rate, mean class accuracy, mean precision and mean recall at one threshold,
    and per class (``by_class``: objects, detection rate as any class, precision). With
    ``alarm_group_iou``, also ``alarms``: precision when duplicates on one object are one
    alarm (:func:`dragline_perception.evaluation.alarms.alarm_precision`)."""
    from dragline_perception.evaluation._common import plain
    from dragline_perception.evaluation.alarms import alarm_precision
    from dragline_perception.evaluation.metrics import confusion_matrix

    extra = {} if class_names is None else {"class_names": class_names}
    result = confusion_matrix(
        truth, detections, iou_threshold, score_threshold, count_difficult, **extra
    )
    return {
        "score_threshold": score_threshold,
        "objects": int(result.num_objects),
        "undetected": int(result.num_undetected),
        "detection_rate": plain(result.detection_rate),
        "mean_class_accuracy": plain(result.mean_class_accuracy),
        "precision": plain(result.mean_precision),
        "recall": plain(result.mean_recall),
        "by_class": {
            name: {
                "objects": int(result.num_ground_truth[index]),
                "detection_rate": plain(result.class_detection_rate[index]),
                "precision": plain(result.precision[index]),
            }
            for index, name in enumerate(result.class_names)
            if result.present[index]
        },
        **({} if alarm_group_iou is None else {"alarms": alarm_precision(
            truth, detections, score_threshold, alarm_group_iou, iou_threshold,
            count_difficult, **extra,
        ).as_dict()}),
    }  # fmt: skip


def safety_threshold(
    truth, detections, target: float = SAFETY_DETECTION_RATE, iou_threshold: float = 0.5,
    count_difficult: bool = False, class_names=None, grid=SAFETY_THRESHOLD_GRID,
    confidence: float | None = None,
) -> float | None:
    """The highest score threshold of ``grid`` whose detection rate on these samples is at
    least ``target`` (None if even the lowest misses it). The detection rate can only fall as
    the threshold rises (a detection dropped frees no object), so this is the operating point
    with the most precision that still meets the target. Choose it on scenes other than the
    test set's.

    confidence: if given (e.g. 0.95), the rate must meet ``target`` with that one-sided
    confidence instead: the lower Wilson bound of detected / objects at that level. A rate
    that just meets 99 % on a sample is as likely as not below it on the next one.
    """
    best = None
    for threshold in sorted(grid):
        point = operating_point(
            truth, detections, threshold, iou_threshold, count_difficult, class_names
        )
        rate = point["detection_rate"]
        if confidence is not None:
            rate = detection_rate_lower_bound(
                point["objects"] - point["undetected"], point["objects"], confidence
            )
        if rate < target:
            break
        best = threshold
    return best


def detection_rate_lower_bound(detected: int, objects: int, confidence: float) -> float:
    """One-sided lower confidence bound of a detection rate, Wilson's score interval
    (scipy's ``binomtest(...).proportion_ci``; its two-sided level 2 c - 1 gives the one-sided
    c)."""
    from scipy.stats import binomtest

    if not 0.5 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0.5, 1) (one-sided), got {confidence}")
    if objects == 0:
        return float("nan")
    level = 2.0 * confidence - 1.0
    return float(binomtest(detected, objects).proportion_ci(level, method="wilson").low)


def held_out_scenes(
    count: int, seed: int = 0, size: int = 300
) -> list[tuple[np.ndarray, ImageAnnotation]]:
    """``count`` synthetic scenes no training step sees."""
    from dragline_perception.data.synthetic import generate_scene
    from dragline_perception.training.batches import HELD_OUT_STREAM, scene_seed

    return [generate_scene(scene_seed(seed, HELD_OUT_STREAM, i), size, size) for i in range(count)]


def voc_folder_samples(folder: str | Path) -> list[tuple[np.ndarray, ImageAnnotation]]:
    from dragline_perception.training.batches import read_rgb, voc_folder_items

    return [(read_rgb(path), a) for a, path in voc_folder_items(Path(folder))]


def detect_all(
    detector, samples, batch_size: int = 8, progress: bool = True, settings=None
) -> list:
    """The detector's detections of every sample's image, in batches (post-processed with
    ``settings``, a :class:`PostprocessSettings`, when given; else the detector's own)."""
    from tqdm import tqdm

    detections = []
    for first in tqdm(
        range(0, len(samples), batch_size), desc="evaluate", unit="batch", disable=not progress
    ):
        images = [image for image, _ in samples[first : first + batch_size]]
        detections.extend(
            detector.detect(images) if settings is None else detector.detect(images, settings)
        )
    return detections


def evaluate_detector(
    detector,
    samples: Sequence[tuple[np.ndarray, ImageAnnotation]],
    out_dir: str | Path | None = None,
    score_threshold: float = 0.5,
    iou_threshold: float = 0.5,
    count_difficult: bool = False,
    batch_size: int = 8,
    progress: bool = True,
    extra_thresholds: Sequence[float] = (),
    settings=None,
    alarm_group_iou: float | None = None,
) -> dict:
    """Run ``detector`` over ``samples`` and compute the figures; write them to ``out_dir``.

    ``operating_points`` holds the figures at :data:`OPERATING_POINTS` and at each of
    ``extra_thresholds`` (e.g. a safety threshold chosen on other scenes). ``settings``: the
    :class:`PostprocessSettings` to detect with (the detector's own when None); its
    ``score_threshold`` must not exceed the lowest threshold reported. ``alarm_group_iou``:
    each operating point also gets its alarm precision (see :func:`operating_point`).
    """
    from dragline_perception.evaluation._common import plain
    from dragline_perception.evaluation.metrics import (
        confusion_matrix,
        detection_rate_by_size,
        voc_map,
    )
    from dragline_perception.evaluation.report import plot_class_metrics, plot_confusion_matrix

    truth = [annotation for _, annotation in samples]
    started = time.perf_counter()
    detections = detect_all(detector, samples, batch_size, progress, settings)
    seconds = time.perf_counter() - started
    names = tuple(detector.class_names)
    mean_ap = voc_map(truth, detections, iou_threshold, class_names=names)
    confusion = confusion_matrix(
        truth, detections, iou_threshold, score_threshold, count_difficult, class_names=names
    )
    figures = {
        "map50": mean_ap.mean_ap,
        "detection_rate": confusion.detection_rate,
        "mean_class_accuracy": confusion.mean_class_accuracy,
        "accuracy": confusion.accuracy,
        "precision": confusion.mean_precision,
        "recall": confusion.mean_recall,
        "images": len(samples),
        "objects": confusion.num_objects,
        "undetected": confusion.num_undetected,
        "score_threshold": score_threshold,
        "iou_threshold": iou_threshold,
        "count_difficult": count_difficult,
        "seconds": round(seconds, 2),
        # where the misses are: COCO size bins, and the rate at lower score thresholds
        "detection_rate_by_size": detection_rate_by_size(
            truth, detections, iou_threshold, score_threshold, class_names=names
        ),
        "detection_rate_by_class": {
            name: {
                "objects": int(confusion.num_ground_truth[index]),
                "rate": plain(confusion.class_detection_rate[index]),
            }
            for index, name in enumerate(names)
            if confusion.present[index]
        },
        "detection_rate_by_score_threshold": {
            f"{t:g}": plain(
                confusion_matrix(
                    truth, detections, iou_threshold, t, count_difficult, class_names=names
                ).detection_rate
            )
            for t in OPERATING_POINTS
        },
        "operating_points": [
            operating_point(
                truth, detections, t, iou_threshold, count_difficult, names, alarm_group_iou
            )
            for t in sorted({*OPERATING_POINTS, *extra_thresholds})
        ],
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        report = {
            "figures": figures,
            "thesis_model_2": THESIS_FIGURES,
            "map": mean_ap.as_dict(),
            "confusion": confusion.as_dict(),
        }
        write_text(out / "metrics.json", json.dumps(report, indent=2, allow_nan=False) + "\n")
        plot_confusion_matrix(confusion, out / "confusion.png")
        plot_class_metrics(out / "class_metrics.png", mean_ap, confusion)
    return figures


def video_protocol(
    detector,
    cycles: int = 5,
    video_fps: float = 1.0,
    sample_rate_hz: float = 0.2,
    class_name: str | None = "Dragline Bucket",
    score_threshold: float = 0.5,
    progress: bool = True,
) -> dict:
    """Thesis 4.6.2 on synthetic dragline cycles: detection rate per operating phase.

    ``cycles`` loading cycles (seeds 0..cycles-1 of :mod:`data.stereo_scenes`, left camera,
    640x480) are rendered as videos at ``video_fps``, placed end to end in time, and frames
    are sampled from them at ``sample_rate_hz`` (0.2 fps, as the thesis did); in each sampled
    frame every visible object of ``class_name`` (all equipment and people when None) counts.
    """
    from tqdm import tqdm

    from dragline_perception.data.annotations import ImageAnnotation
    from dragline_perception.data.stereo_scenes import CycleConfig, cycle_frames
    from dragline_perception.evaluation.video import VideoFrame, detection_rate_by_phase

    base = CycleConfig()
    cycle = dataclasses.replace(
        base, frames=int(round(base.duration_s * video_fps)), frame_rate_hz=video_fps
    )
    frames = []
    bar = tqdm(total=cycles * cycle.frames, desc="video", unit="frame", disable=not progress)
    for seed in range(cycles):
        for frame in cycle_frames(cycle=cycle, seed=seed):
            boxes, labels = [], []
            for obj in frame.objects:
                if obj.left is not None and obj.left.visible:
                    boxes.append(obj.left.visible_box)
                    labels.append(obj.class_id)
            height, width = frame.left_image.shape[:2]
            truth = ImageAnnotation(f"cycle{seed}-{frame.index}", width, height, boxes, labels)
            detections = detector.detect([frame.left_image])[0]
            frames.append(
                VideoFrame(seed * cycle.duration_s + frame.time_s, frame.phase, truth, detections)
            )
            bar.update()
    bar.close()
    result = detection_rate_by_phase(
        frames,
        sample_rate_hz=sample_rate_hz,
        class_name=class_name,
        score_threshold=score_threshold,
        class_names=tuple(detector.class_names),
    )
    return result.as_dict()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dragline evaluate",
        description=(
            "Score a DragNet model on held-out synthetic scenes (or a VOC folder): mAP@0.5, "
            "confusion matrix with Undetected column, detection rate, precision, recall. "
            "Prints one JSON line; with --out writes metrics.json and two plots."
        ),
    )
    parser.add_argument("--model", help="checkpoint (default: the bundled model)")
    parser.add_argument("--count", type=int, default=300, help="held-out scenes (300)")
    parser.add_argument("--seed", type=int, default=0, help="held-out stream seed (0)")
    parser.add_argument("--size", type=int, default=300, help="scene size in pixels (300)")
    parser.add_argument("--voc-folder", help="evaluate on this LabelImg VOC folder instead")
    parser.add_argument("--score-threshold", type=float, default=0.5, help="default 0.5")
    parser.add_argument("--count-difficult", action="store_true", help="keep difficult objects")
    parser.add_argument("--backend", default="eager", choices=("eager", "torchscript", "opencv"))
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--out", help="folder for metrics.json, confusion.png, class_metrics.png")
    parser.add_argument(
        "--video",
        action="store_true",
        help="also run the 0.2 fps video protocol of thesis 4.6.2 (bucket detection rate per "
        "operating phase) on synthetic dragline cycles",
    )
    parser.add_argument("--cycles", type=int, default=5, help="video cycles (5)")
    parser.add_argument("--no-progress", action="store_true")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from dragline_perception.detection.detector import Detector
    from dragline_perception.errors import PerceptionError

    try:
        detector = Detector.from_file(args.model, args.backend, args.device)
        samples = (
            voc_folder_samples(args.voc_folder)
            if args.voc_folder
            else held_out_scenes(args.count, args.seed, args.size)
        )
        figures = evaluate_detector(
            detector,
            samples,
            args.out,
            score_threshold=args.score_threshold,
            count_difficult=args.count_difficult,
            progress=not args.no_progress,
        )
        if args.video:
            video = video_protocol(
                detector, args.cycles, score_threshold=args.score_threshold,
                progress=not args.no_progress,
            )
            figures["video"] = video
            if args.out:
                write_text(Path(args.out) / "video.json", json.dumps(video, indent=2) + "\n")
    except (PerceptionError, FileNotFoundError, NotADirectoryError) as err:
        print(f"dragline evaluate: {err}", file=sys.stderr)
        return 1
    print(json.dumps(figures))
    return 0
