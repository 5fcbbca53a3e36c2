"""Write the bundled model's card from its training run and its held-out evaluation.

``model_card.json`` holds the figures (``map50``, ``detection_rate``, ``precision``,
``recall`` and the rest of :func:`evaluate.evaluate_detector`'s output) with the training
budget; ``MODEL_CARD.md`` says the same for people, beside the thesis's Model 2. Both are
generated, so they cannot drift from the run they describe.
"""

from __future__ import annotations

import csv
import json
import tomllib
from pathlib import Path

from dragline_perception.training.evaluate import (
    ALARM_GROUP_IOU,
    SAFETY_DETECTION_RATE,
    SAFETY_THRESHOLD_GRID,
    THESIS_FIGURES,
)
from dragline_sim.files import write_text

__all__ = ["VALIDATION_SEED", "write_model_card"]

#: seed of the validation scenes the safety operating point is chosen on (the test set is
#: seed 0 of the same held-out stream; training draws from another stream)
VALIDATION_SEED = 1
#: the safety operating point must reach the target rate with this one-sided confidence on
#: the validation scenes: picked at the bare 99 %, a threshold reached 98.83 % and 98.98 % on
#: the test set (300 and 1,000 validation scenes; docs/dragnet_eval/small_anchors_ab/)
SAFETY_CONFIDENCE = 0.95
#: the mean alarm precision an operator can keep the safety point on (issue 24)
ALARM_PRECISION_TARGET = 0.80


def _training_summary(run_dir: Path) -> dict:
    config = tomllib.loads((run_dir / "config.toml").read_text())
    with (run_dir / "loss.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    return {
        "model": config["model"],
        "train": config["train"],
        "steps": int(rows[-1]["step"]),
        "images_seen": int(rows[-1]["step"]) * int(config["train"]["batch_size"]),
        "first_logged_loss": float(rows[0]["total"]),
        "last_logged_loss": float(rows[-1]["total"]),
        "training_seconds": float(rows[-1]["seconds"]),
    }


def _misses(metrics: dict) -> list[str]:
    """Where the undetected objects are: by COCO size bin and against the score threshold."""
    if "detection_rate_by_size" not in metrics:
        return []
    pct = lambda v: "-" if v is None else f"{100 * v:.1f} %"  # noqa: E731
    lines = [
        "Where the misses are (same set; size is sqrt(box area) at 300 px):",
        "",
        "| objects | count | detection rate |",
        "|---|---|---|",
    ]
    bounds = {"small": "< 32 px", "medium": "32-96 px", "large": ">= 96 px"}
    for name, row in metrics["detection_rate_by_size"].items():
        lines.append(f"| {name} ({bounds.get(name, '')}) | {row['objects']} | {pct(row['rate'])} |")
    by_class = metrics.get("detection_rate_by_class", {})
    if by_class:
        lines += [
            "",
            "By class (detected as any class; Human is the class a safety stop is for):",
            "",
            "| class | objects | detection rate |",
            "|---|---|---|",
            *(
                f"| {name} | {row['objects']} | {pct(row['rate'])} |"
                for name, row in by_class.items()
            ),
        ]
    points = metrics.get("operating_points", [])
    if points:
        lines += [
            "",
            "The same set at other score thresholds (the detection rate rises as the threshold "
            "falls, precision falls):",
            "",
            "| score threshold | detection rate | mean class accuracy | mean precision | "
            "mean recall |",
            "|---|---|---|---|---|",
        ]
        for row in points:
            lines.append(
                f"| {row['score_threshold']:g} | {100 * row['detection_rate']:.2f} % | "
                f"{pct(row['mean_class_accuracy'])} | {pct(row['precision'])} | "
                f"{pct(row['recall'])} |"
            )
    return [*lines, ""]


def _safety(metrics: dict) -> list[str]:
    """The thesis's 99 % safety threshold, at 0.5 and at the operating point chosen for it
    (two decimals: 98.96 % must not read as 99.0 %)."""
    pct = lambda v: f"{100 * v:.2f} %"  # noqa: E731
    met = lambda v: "met" if v >= SAFETY_DETECTION_RATE else "not met"  # noqa: E731
    lines = [
        f"The thesis's safety threshold is a detection rate of at least "
        f"{100 * SAFETY_DETECTION_RATE:.0f} % (Table 4.5): {met(metrics['detection_rate'])} "
        f"at score threshold {metrics['score_threshold']:g} ({pct(metrics['detection_rate'])}).",
    ]
    safety = metrics.get("safety_operating_point")
    if safety is None:
        return [*lines, ""]
    if safety["score_threshold"] is None:
        return [
            *lines,
            f"No score threshold down to {min(SAFETY_THRESHOLD_GRID)} reaches it on the "
            f"{safety['validation_images']} validation scenes.",
            "",
        ]
    test = safety["test"]
    level = safety.get("confidence")
    confident = (
        ""
        if level is None
        else f" with {100 * level:.0f} % confidence (the lower Wilson bound of the rate)"
    )
    return [
        *lines,
        "",
        f"**Safety operating point: score threshold {safety['score_threshold']:g}**, the "
        f"highest (in steps of 0.01) whose detection rate reaches "
        f"{100 * SAFETY_DETECTION_RATE:.0f} % on {safety['validation_images']} validation "
        f"scenes{confident} ({safety['validation_scenes']}; "
        f"{pct(safety['validation_detection_rate'])} there), not on the test set. On the test "
        "set it gives a detection rate of "
        f"{pct(test['detection_rate'])} ({met(test['detection_rate'])}), mean class accuracy "
        f"{pct(test['mean_class_accuracy'])}, mean precision {pct(test['precision'])} and "
        f"mean recall {pct(test['recall'])}. Run the node with `score_threshold` "
        f"{safety['score_threshold']:g} where a missed object costs more than a false one.",
        "",
        *_calibrated_safety(metrics),
    ]


def _calibrated_safety(metrics: dict) -> list[str]:
    """The safety operating point with per-class calibrated scores, and both points by class."""
    pct = lambda v: "-" if v is None else f"{100 * v:.2f} %"  # noqa: E731
    old = metrics["safety_operating_point"]
    new = metrics.get("calibrated_safety_operating_point")
    if new is None:
        return []
    if new["score_threshold"] is None:
        return [
            "With calibrated scores no threshold reaches the safety rate on the validation "
            "scenes.",
            "",
        ]
    test = new["test"]
    lines = [
        f"**Calibrated safety operating point: calibrated score threshold "
        f"{new['score_threshold']:g}.** Scores calibrated per class (Platt scaling, "
        "`sigmoid(slope[c] * logit + intercept[c])`, fitted on the same validation scenes to "
        "the chance that a detection is a true positive of its class; "
        "`PostprocessSettings.calibration`, parameters in `model_card.json` under "
        "`held_out.calibrated_safety_operating_point.calibration`), then the same rule "
        f"({pct(new['validation_detection_rate'])} on the validation scenes). On the test set: "
        f"detection rate {pct(test['detection_rate'])} (lower 95 % bound "
        f"{pct(new['test_detection_rate_lower_bound'])}), mean precision "
        f"{pct(test['precision'])}, mean recall {pct(test['recall'])} (uncalibrated point: "
        f"{pct(old['test']['detection_rate'])}, lower bound "
        f"{pct(old.get('test_detection_rate_lower_bound'))}, precision "
        f"{pct(old['test']['precision'])}).",
        "",
        *_alarms(old["test"], test),
        "Both safety operating points on the test set, by class (detection rate as any class; "
        "precision of the class's detections, and of the alarms it leads):",
        "",
        f"| class | objects | detection rate @ {old['score_threshold']:g} | precision @ "
        f"{old['score_threshold']:g} | detection rate @ calibrated {new['score_threshold']:g} "
        f"| precision @ calibrated {new['score_threshold']:g} | alarm precision @ calibrated "
        f"{new['score_threshold']:g} |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, row in old["test"]["by_class"].items():
        cal = test["by_class"][name]
        alarm = test.get("alarms", {}).get("by_class", {}).get(name, {})
        lines.append(
            f"| {name} | {row['objects']} | {pct(row['detection_rate'])} | "
            f"{pct(row['precision'])} | {pct(cal['detection_rate'])} | "
            f"{pct(cal['precision'])} | {pct(alarm.get('precision'))} |"
        )
    return [*lines, ""]


def _alarms(old_test: dict, test: dict) -> list[str]:
    """Precision when the detections on one object are one alarm (evaluation/alarms.py)."""
    alarms, old = test.get("alarms"), old_test.get("alarms")
    if alarms is None:
        return []
    pct = lambda v: "-" if v is None else f"{100 * v:.2f} %"  # noqa: E731
    met = "met" if alarms["mean_precision"] >= ALARM_PRECISION_TARGET else "not met"
    return [
        f"**Alarms.** At that point many detections are further boxes on an object already "
        "found: another class read on it, or a shifted box of its own class. Grouped into "
        f"alarms (class-agnostic: every detection at IoU >= {alarms['group_iou']:g} with "
        "a better one is one of its alternatives, keeping its box and class; "
        "`dragline_perception/evaluation/alarms.py`), the same "
        f"{alarms['detections']} detections are {alarms['alarms']} alarms, and the mean "
        f"alarm precision is **{pct(alarms['mean_precision'])}** (pooled "
        f"{pct(alarms['pooled_precision'])}; target {100 * ALARM_PRECISION_TARGET:.0f} %: "
        f"{met}) at the same detection rate, which grouping does not change "
        "(objects are assigned to detections as in the confusion matrix). What grouping costs: "
        f"{alarms['alarms_on_several_objects']} alarms are right on two or more objects, and "
        f"{alarms['objects_by_alternative']} objects are found by an alarm's alternative, "
        "not its lead (its class is then another object's)."
        + (
            ""
            if old is None
            else f" Uncalibrated point: {pct(old['mean_precision'])} over {old['alarms']} "
            "alarms."
        ),
        "",
    ]


def write_model_card(
    run_dir: str | Path, metrics: dict, out_dir: str | Path, model_file: str, machine: str
) -> tuple[Path, Path]:
    """Write ``model_card.json`` and ``MODEL_CARD.md`` into ``out_dir``."""
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    training = _training_summary(run_dir)
    card = {
        "model_file": model_file,
        "held_out": metrics,
        "thesis_model_2": THESIS_FIGURES,
        "training": training,
        "machine": machine,
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "model_card.json"
    write_text(json_path, json.dumps(card, indent=2) + "\n")
    model, train = training["model"], training["train"]
    pct = lambda v: f"{100 * v:.1f} %"  # noqa: E731
    hours = training["training_seconds"] / 3600
    lines = [
        "# Model card: the bundled DragNet",
        "",
        f"File: `{model_file}` (generated by `dragline_perception.training.model_card`; the",
        "figures below are copied from `model_card.json`, which the evaluation wrote).",
        "",
        "## What it is",
        "",
        f"MobileNetV1-SSD (thesis 4.4.7) with width multiplier {model['width_multiplier']}, "
        f"input {model['input_size']} x {model['input_size']} px,",
        f"activation {model['activation']}, {len(model['class_names'])} classes "
        "(thesis Figure 4.16's label map), sigmoid scores, NMS at IoU "
        f"{model['nms_iou_threshold']}.",
        *(
            [
                f"Anchors at scales {model['min_scale']}-{model['max_scale']} (Table 4.2), and on "
                f"the lowest feature map also boxes of scale {model['small_anchor_scale']} at "
                f"aspect ratios {model['small_anchor_ratios']} (added to a trained model by "
                "`dragline_perception.training.surgery`, then fine-tuned).",
            ]
            if model.get("small_anchor_ratios")
            else []
        ),
        "",
        "## Data",
        "",
        "Procedural synthetic mine scenes only (`dragline_perception.data.synthetic`, see",
        "`docs/synthetic_scenes.md`): 1-4 machines or people over 1-3 formation textures, with",
        "varied scale, pose, lighting, occlusion, blur and noise, and exact boxes. Each batch is",
        "new scenes, so the model never saw the same image twice; augmentation per batch: 0 to "
        f"{train['max_augmentations_per_batch']} of {', '.join(train['augmentations'])}",
        "(the thesis's Model 2 set).",
        "",
        "## Training budget",
        "",
        f"- {training['steps']} RMSProp steps of {train['batch_size']} images "
        f"({training['images_seen']} scenes), {hours:.2f} h on {machine}.",
        f"- Learning rate {train['learning_rate']} x {train['lr_decay_factor']} every "
        f"{train['lr_decay_steps']} steps"
        + (
            f", and x {train['lr_cooldown_factor']} from step {train['lr_cooldown_step']:,} "
            "on (a cool-down)"
            if train.get("lr_cooldown_step")
            else ""
        )
        + f", momentum {train['momentum']}, "
        f"decay {train['rms_decay']}, epsilon {train['rms_epsilon']}, "
        f"L2 {train['weight_decay']}.",
        f"- Loss (eq. 4.23 per positive anchor) {training['first_logged_loss']:.2f} at the first "
        f"log, {training['last_logged_loss']:.2f} at the last (single batches; the curve is "
        "`training_run/loss.png`).",
        "- Batch-norm statistics re-estimated on fresh scenes before saving.",
        "- Resume: `dragline train --config dragline_perception/models/dragnet_bundled.toml "
        "--run-dir dragline_perception/models/training_run --steps N`.",
        "",
        "## Held-out synthetic test set",
        "",
        f"{metrics['images']} scenes with seeds no training batch used, {metrics['objects']} "
        f"objects (VOC 'difficult' ones excluded), score threshold "
        f"{metrics['score_threshold']}, IoU {metrics['iou_threshold']}.",
        "",
        "| figure | this model (synthetic) | thesis Model 2 (real images) |",
        "|---|---|---|",
        f"| mAP@0.5 | {metrics['map50']:.3f} | not reported |",
        f"| detection rate | {pct(metrics['detection_rate'])} | "
        f"{pct(THESIS_FIGURES['detection_rate'])} |",
        f"| mean class accuracy | {pct(metrics['mean_class_accuracy'])} | "
        f"{pct(THESIS_FIGURES['mean_class_accuracy'])} |",
        f"| mean precision | {pct(metrics['precision'])} | "
        f"{pct(THESIS_FIGURES['mean_precision'])} |",
        f"| mean recall | {pct(metrics['recall'])} | {pct(THESIS_FIGURES['mean_recall'])} |",
        "",
        *_safety(metrics),
        *(
            [
                f"Video protocol of 4.6.2 (0.2 fps, synthetic dragline cycles, bucket): "
                f"{pct(metrics['video_bucket_detection_rate'])} of "
                f"{metrics['video_sampled_frames']} sampled frames; per phase in "
                "`docs/dragnet_eval/video.json`.",
                "",
            ]
            if "video_bucket_detection_rate" in metrics
            else []
        ),
        *_misses(metrics),
        "Reproduce: `dragline evaluate --count "
        f"{metrics['images']} --video --out <folder>` (plots: `confusion.png`, "
        "`class_metrics.png`; this run's are in `docs/dragnet_eval/`).",
        "",
        "## What it can and cannot do",
        "",
        "It detects the procedural shapes and textures it was trained on. It has never seen a",
        "real mine image, and nothing here is evidence of how it would do on one: the numbers",
        "above are not comparable with the thesis's, which come from real photographs. It is",
        "the detector for tests, for the stereo sample bag and for checking the pipeline end to",
        "end; for a site, retrain on labelled real images (`dragline train --data <VOC folder>`).",
        "",
    ]
    md_path = out_dir / "MODEL_CARD.md"
    write_text(md_path, "\n".join(lines))
    return json_path, md_path


def main(argv=None) -> int:
    """Re-evaluate a model on the held-out scenes (and the video protocol) and write its card."""
    import argparse
    from dataclasses import replace

    from dragline_perception.detection.detector import BUNDLED_MODEL, Detector
    from dragline_perception.detection.postprocess import ScoreCalibration
    from dragline_perception.evaluation.calibration import fit_platt, true_positive_flags
    from dragline_perception.training.evaluate import (
        detect_all,
        detection_rate_lower_bound,
        evaluate_detector,
        held_out_scenes,
        operating_point,
        safety_threshold,
        video_protocol,
    )

    models = Path(BUNDLED_MODEL).parent
    parser = argparse.ArgumentParser(
        prog="python -m dragline_perception.training.model_card",
        description="Evaluate a DragNet checkpoint on the held-out synthetic scenes and the "
        "0.2 fps video protocol, then write model_card.json and MODEL_CARD.md.",
    )
    parser.add_argument("--model", default=str(BUNDLED_MODEL), help="checkpoint (bundled)")
    parser.add_argument("--run-dir", default=str(models / "training_run"), help="its run folder")
    parser.add_argument("--out", default=str(models), help="folder for the card (models/)")
    parser.add_argument("--eval-dir", default="docs/dragnet_eval", help="metrics and plots")
    parser.add_argument("--count", type=int, default=300, help="held-out scenes (300)")
    parser.add_argument(
        "--validation-count", type=int, default=1000,
        help="validation scenes the safety operating point is chosen on (1000: on 300, one "
        "point of detection rate is about 14 objects, and a pick there missed 99 %% on the "
        "test set by 0.2 points)",
    )  # fmt: skip
    parser.add_argument("--score-threshold", type=float, default=0.5)
    parser.add_argument(
        "--machine", default="this project's 2-core CPU VM (no GPU), shared with other work"
    )
    args = parser.parse_args(argv)
    detector = Detector.from_file(args.model, "eager", "cpu")
    validation = held_out_scenes(args.validation_count, seed=VALIDATION_SEED)
    validation_truth = [annotation for _, annotation in validation]
    validation_detections = detect_all(detector, validation, progress=False)
    threshold = safety_threshold(
        validation_truth, validation_detections, confidence=SAFETY_CONFIDENCE
    )
    test_scenes = held_out_scenes(args.count)
    metrics = evaluate_detector(
        detector, test_scenes, args.eval_dir, args.score_threshold,
        progress=False, extra_thresholds=() if threshold is None else (threshold,),
        alarm_group_iou=ALARM_GROUP_IOU,
    )  # fmt: skip

    def lower_bound(point):
        return detection_rate_lower_bound(
            point["objects"] - point["undetected"], point["objects"], SAFETY_CONFIDENCE
        )

    def safety_point(chosen, truth, detections, points):
        test = None if chosen is None else next(
            p for p in points if p["score_threshold"] == chosen
        )  # fmt: skip
        return {
            "score_threshold": chosen,
            "validation_images": len(validation),
            "confidence": SAFETY_CONFIDENCE,
            "validation_scenes": f"held-out stream, seed {VALIDATION_SEED}",
            "validation_detection_rate": None
            if chosen is None
            else operating_point(truth, detections, chosen)["detection_rate"],
            "test": test,
            "test_detection_rate_lower_bound": None if test is None else lower_bound(test),
        }

    metrics["safety_operating_point"] = safety_point(
        threshold, validation_truth, validation_detections, metrics["operating_points"]
    )
    # calibrated scores: fitted on the validation detections, then the same rule
    slopes, intercepts = fit_platt(
        validation_detections,
        true_positive_flags(validation_truth, validation_detections),
        len(detector.class_names),
    )
    calibrated = replace(
        detector.settings,
        calibration=ScoreCalibration(slopes, intercepts),
        score_threshold=min(SAFETY_THRESHOLD_GRID),
    )
    calibrated_validation = detect_all(detector, validation, progress=False, settings=calibrated)
    calibrated_threshold = safety_threshold(
        validation_truth, calibrated_validation, confidence=SAFETY_CONFIDENCE
    )
    calibrated_test = evaluate_detector(
        detector, test_scenes, None, args.score_threshold, progress=False, settings=calibrated,
        extra_thresholds=() if calibrated_threshold is None else (calibrated_threshold,),
        alarm_group_iou=ALARM_GROUP_IOU,
    )  # fmt: skip
    metrics["calibrated_safety_operating_point"] = {
        **safety_point(
            calibrated_threshold,
            validation_truth,
            calibrated_validation,
            calibrated_test["operating_points"],
        ),
        "calibration": calibrated.calibration.to_dict(),
        "post_processing_score_threshold": calibrated.score_threshold,
    }
    video = video_protocol(detector, score_threshold=args.score_threshold, progress=False)
    write_text(Path(args.eval_dir, "video.json"), json.dumps(video, indent=2) + "\n")
    metrics["video_bucket_detection_rate"] = video["overall"]["detection_rate"]
    metrics["video_sampled_frames"] = video["overall"]["frames"]
    model_file = Path(args.model).resolve()
    try:
        model_file = model_file.relative_to(Path.cwd())
    except ValueError:
        pass
    for path in write_model_card(args.run_dir, metrics, args.out, str(model_file), args.machine):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
