"""``dragline hparams``: the DragNet hyper-parameter experiment of thesis Table 4.4 / 5.2.

Six trainings, one factor at a time from the base model (localization weight 1.0, ReLU6, IoU
matcher): localization weight 0.5 and 2.0, activation ReLU and none, IoA similarity. Each
trains in its own run folder under ``--out`` (so an interrupted experiment resumes: finished
runs are skipped, a partial one continues from its checkpoint), is scored on the same held-out
scenes, and one plot compares them: mAP@0.5, detection rate and final loss per configuration.
The thesis trained each for 50,000 steps; the default here is far less, so read the result as
a ranking under a small budget.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from dragline_sim.files import atomic_path, write_text

__all__ = ["EXPERIMENT", "main", "run_experiment"]

#: name -> DragNetConfig changes from the base model (Table 4.4's parameters and scope).
EXPERIMENT: dict[str, dict] = {
    "base (alpha 1, ReLU6, IoU)": {},
    "alpha 0.5": {"localization_weight": 0.5},
    "alpha 2.0": {"localization_weight": 2.0},
    "ReLU": {"activation": "relu"},
    "no activation": {"activation": "none"},
    "IoA similarity": {"similarity": "ioa"},
}


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_")


def run_experiment(
    out_dir: str | Path,
    model_cfg,
    train_cfg,
    eval_count: int = 100,
    progress: bool = True,
) -> list[dict]:
    """Train and score every configuration of :data:`EXPERIMENT`; returns one row each."""
    from dragline_perception.detection.detector import Detector
    from dragline_perception.detection.model import load_model
    from dragline_perception.training.evaluate import evaluate_detector, held_out_scenes
    from dragline_perception.training.train import train

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    samples = held_out_scenes(eval_count, size=train_cfg.scene_size)
    rows = []
    for name, changes in EXPERIMENT.items():
        run_dir = out / _slug(name)
        result_file = run_dir / "result.json"
        if result_file.exists():
            row = json.loads(result_file.read_text())
            if row.get("steps") == train_cfg.steps:
                rows.append(row)
                continue
        cfg = dataclasses.replace(model_cfg, **changes)
        trained = train(train_cfg, cfg, run_dir, progress=progress)
        detector = Detector(load_model(trained.model_path), "eager", train_cfg.device)
        figures = evaluate_detector(detector, samples, run_dir / "eval", progress=progress)
        row = {
            "name": name,
            "changes": changes,
            "steps": trained.steps,
            "final_loss": trained.last_loss,
            "map50": figures["map50"],
            "detection_rate": figures["detection_rate"],
            "precision": figures["precision"],
            "recall": figures["recall"],
        }
        write_text(result_file, json.dumps(row, indent=2) + "\n")
        rows.append(row)
    write_text(out / "results.json", json.dumps(rows, indent=2) + "\n")
    plot_experiment(rows, out / "hparams.png")
    return rows


def plot_experiment(rows: list[dict], path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(10, 4.2))
    FigureCanvasAgg(figure)
    names = [r["name"] for r in rows]
    axes = figure.subplots(1, 2)
    width = 0.38
    xs = range(len(rows))
    axes[0].bar([x - width / 2 for x in xs], [r["map50"] for r in rows], width, label="mAP@0.5")
    axes[0].bar(
        [x + width / 2 for x in xs], [r["detection_rate"] for r in rows], width,
        label="detection rate",
    )
    axes[0].set_ylim(0, 1.05)
    axes[0].set_title(f"held-out synthetic scenes, {rows[0]['steps']} steps each")
    axes[0].legend(loc="lower right")
    axes[1].bar(list(xs), [r["final_loss"] for r in rows], 0.6, color="tab:gray")
    axes[1].set_title("final training loss (eq. 4.23)")
    for ax in axes:
        ax.set_xticks(list(xs))
        ax.set_xticklabels(names, rotation=30, ha="right", fontsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    figure.suptitle("DragNet hyper-parameter experiment (thesis Table 4.4)")
    figure.tight_layout()
    with atomic_path(path) as tmp:
        figure.savefig(tmp, dpi=110)
    return path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dragline hparams",
        description=(
            "Thesis Table 4.4: train six DragNet variants (localization weight 0.5/1/2, "
            "activation ReLU6/ReLU/none, IoU/IoA matcher, one factor at a time), score each on "
            "the same held-out scenes and plot the comparison (hparams.png). Resumable."
        ),
    )
    parser.add_argument("--out", required=True, help="experiment folder")
    parser.add_argument("--config", help="TOML with [model] and [train] tables for the base")
    parser.add_argument("--steps", type=int, default=500, help="steps per variant (500)")
    parser.add_argument("--eval-count", type=int, default=100, help="held-out scenes (100)")
    parser.add_argument("--width-multiplier", type=float, default=0.25, help="default 0.25")
    parser.add_argument("--no-progress", action="store_true")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from dragline_perception.detection.config import DragNetConfig
    from dragline_perception.errors import PerceptionError
    from dragline_perception.training.config import TrainConfig

    try:
        model_cfg = DragNetConfig.from_toml(args.config) if args.config else DragNetConfig()
        train_cfg = TrainConfig.from_toml(args.config) if args.config else TrainConfig()
        if not args.config:
            model_cfg = dataclasses.replace(model_cfg, width_multiplier=args.width_multiplier)
        train_cfg = dataclasses.replace(train_cfg, steps=args.steps)
        rows = run_experiment(args.out, model_cfg, train_cfg, args.eval_count, not args.no_progress)
    except (PerceptionError, FileNotFoundError) as err:
        print(f"dragline hparams: {err}", file=sys.stderr)
        return 1
    for row in rows:
        print(json.dumps(row))
    return 0
