"""``dragline train``: train or resume a DragNet run (thesis 4.4.8, Table 4.3)."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence

__all__ = ["main"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dragline train",
        description=(
            "Train DragNet (MobileNetV1-SSD) with RMSProp on synthetic scenes or a LabelImg "
            "VOC folder. Running again on the same --run-dir resumes from its checkpoint. "
            "Writes config.toml, checkpoint.pt, loss.csv, loss.png and model.pt."
        ),
    )
    parser.add_argument("--config", help="TOML file with [model] and [train] tables")
    parser.add_argument("--run-dir", required=True, help="folder for this run's files")
    parser.add_argument("--steps", type=int, help="train up to this many steps")
    parser.add_argument("--batch-size", type=int, help="images per step (Table 4.3: 10)")
    parser.add_argument("--width-multiplier", type=float, help="MobileNet width (1.0)")
    parser.add_argument("--input-size", type=int, help="network input in pixels (300)")
    parser.add_argument("--data", help="'synthetic' or a folder of VOC XML + images")
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), help="default auto")
    parser.add_argument("--threads", type=int, help="torch CPU threads (0: default)")
    parser.add_argument("--seed", type=int, help="seed of scenes, augmentation and weights")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from dragline_perception.detection.config import DragNetConfig
    from dragline_perception.errors import PerceptionError
    from dragline_perception.training.config import TrainConfig
    from dragline_perception.training.train import train

    try:
        model_cfg = DragNetConfig.from_toml(args.config) if args.config else DragNetConfig()
        train_cfg = TrainConfig.from_toml(args.config) if args.config else TrainConfig()
        model_over = {
            "width_multiplier": args.width_multiplier,
            "input_size": args.input_size,
        }
        train_over = {
            "steps": args.steps,
            "batch_size": args.batch_size,
            "data": args.data,
            "device": args.device,
            "threads": args.threads,
            "seed": args.seed,
        }
        model_cfg = dataclasses.replace(
            model_cfg, **{k: v for k, v in model_over.items() if v is not None}
        )
        train_cfg = dataclasses.replace(
            train_cfg, **{k: v for k, v in train_over.items() if v is not None}
        )
        result = train(train_cfg, model_cfg, args.run_dir, progress=not args.no_progress)
    except (PerceptionError, FileNotFoundError, FloatingPointError) as err:
        print(f"dragline train: {err}", file=sys.stderr)
        return 1
    print(
        json.dumps(
            {
                "run_dir": str(result.run_dir),
                "model": str(result.model_path),
                "steps": result.steps,
                "first_loss": result.first_loss,
                "last_loss": result.last_loss,
                "seconds": round(result.seconds, 1),
            }
        )
    )
    return 0
