"""Add small anchors to a trained DragNet without training it again from scratch.

``python -m dragline_perception.training.surgery CHECKPOINT --run-dir NEW_RUN`` writes a
training checkpoint whose model also has the small boxes of
:mod:`dragline_perception.detection.anchors` on its lowest feature map (``small_anchor_scale``,
``small_anchor_ratios``). Everything else is the input's: the backbone, the other heads, the
step count, the elapsed time and RMSProp's state. The lowest layer's box and class
convolutions gain output rows for the new anchors, copied from the input's anchor of the
nearest aspect ratio at the same cell (their RMSProp mean squares and momenta likewise), so:

- on every old anchor the new model gives exactly the old outputs;
- a new anchor starts from its source anchor's scores and box codes (codes are relative to
  the anchor, so its first boxes are its source's, shrunk to its size).

``dragline train --run-dir NEW_RUN --steps N`` with the matching ``[model]`` table then
resumes from it (fine-tuning at the learning rate the schedule gives at that step).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

import torch

from dragline_perception.detection.anchors import anchors_per_cell
from dragline_perception.detection.config import DragNetConfig
from dragline_perception.detection.model import build_dragnet, read_checkpoint, save_checkpoint
from dragline_perception.errors import ConfigError

__all__ = ["add_small_anchors", "main", "source_anchors"]

#: the lowest layer's head parameters and the values per anchor in their output rows
_LOWEST_HEAD = {
    "head.box_convs.0.weight": "box",
    "head.box_convs.0.bias": "box",
    "head.class_convs.0.weight": "class",
    "head.class_convs.0.bias": "class",
}


def source_anchors(aspect_ratios: Sequence[float], small_ratios: Sequence[float]) -> list[int]:
    """For each small ratio, the index of the aspect ratio nearest to it (on a log scale)."""
    return [
        min(range(len(aspect_ratios)), key=lambda i: abs(math.log(aspect_ratios[i] / r)))
        for r in small_ratios
    ]


def _rows(old_per_cell: int, sources: Sequence[int], per_anchor: int) -> torch.Tensor:
    """Output rows of the widened convolution, as rows of the old one."""
    old = list(range(old_per_cell * per_anchor))
    new = [s * per_anchor + k for s in sources for k in range(per_anchor)]
    return torch.tensor(old + new, dtype=torch.long)


def _optimizer_names(config: DragNetConfig) -> list[str]:
    """Parameter names in the order of the optimizer's state ids (the training's groups)."""
    from dragline_perception.training.config import TrainConfig
    from dragline_perception.training.train import make_optimizer

    model = build_dragnet(config)
    names = {id(p): n for n, p in model.named_parameters()}
    optimizer = make_optimizer(model, TrainConfig())
    return [names[id(p)] for group in optimizer.param_groups for p in group["params"]]


def add_small_anchors(payload: dict, scale: float, ratios: Sequence[float]) -> dict:
    """The checkpoint ``payload`` (as :func:`read_checkpoint` returns it) with small anchors
    of ``scale`` and ``ratios`` added to its model's lowest layer; see the module docstring.
    The input is not changed."""
    old_cfg = DragNetConfig.from_dict(payload["config"])
    if old_cfg.small_anchor_ratios:
        raise ConfigError(
            f"this model already has small anchors ({old_cfg.small_anchor_ratios} at "
            f"{old_cfg.small_anchor_scale})"
        )
    if not ratios:
        raise ConfigError("give at least one small anchor ratio")
    new_cfg = dataclasses.replace(
        old_cfg, small_anchor_scale=float(scale), small_anchor_ratios=tuple(ratios)
    )
    sources = source_anchors(old_cfg.aspect_ratios, new_cfg.small_anchor_ratios)
    per_cell = anchors_per_cell(old_cfg.aspect_ratios)
    rows = {
        "box": _rows(per_cell, sources, 4),
        "class": _rows(per_cell, sources, old_cfg.num_classes),
    }
    state = dict(payload["state_dict"])
    for name, kind in _LOWEST_HEAD.items():
        state[name] = state[name][rows[kind]].clone()
    out = {**payload, "config": new_cfg.to_dict(), "state_dict": state}
    if "optimizer" in payload:
        names = _optimizer_names(old_cfg)
        optimizer = {**payload["optimizer"], "state": dict(payload["optimizer"]["state"])}
        ids = [i for group in optimizer["param_groups"] for i in group["params"]]
        if len(ids) != len(names):
            raise ConfigError(
                f"the checkpoint's optimizer has {len(ids)} parameters, the model {len(names)}"
            )
        for param_id, name in zip(ids, names, strict=True):
            if name in _LOWEST_HEAD and param_id in optimizer["state"]:
                widened = {}
                for key, value in optimizer["state"][param_id].items():
                    is_per_row = torch.is_tensor(value) and value.ndim >= 1
                    widened[key] = value[rows[_LOWEST_HEAD[name]]].clone() if is_per_row else value
                optimizer["state"][param_id] = widened
        out["optimizer"] = optimizer
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m dragline_perception.training.surgery",
        description=(
            "Write a training checkpoint whose DragNet also has small anchors on its lowest "
            "feature map, its new head rows copied from the nearest-ratio anchor, so that "
            "`dragline train --run-dir RUN_DIR` fine-tunes it from the input's step."
        ),
    )
    parser.add_argument("checkpoint", help="a training checkpoint (checkpoint.pt) or model file")
    parser.add_argument("--run-dir", required=True, help="new run folder (must not hold one)")
    parser.add_argument("--scale", type=float, default=0.1, help="small anchor scale (0.1)")
    parser.add_argument(
        "--ratios", type=float, nargs="+", default=[0.5, 1.0, 2.0],
        help="small anchor aspect ratios, width / height (0.5 1 2)",
    )  # fmt: skip
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from dragline_perception.errors import PerceptionError

    source = Path(args.checkpoint)
    run_dir = Path(args.run_dir)
    target = run_dir / "checkpoint.pt"
    try:
        if target.exists():
            raise ConfigError(f"{target} exists; choose a new run folder")
        payload = add_small_anchors(read_checkpoint(source), args.scale, args.ratios)
        run_dir.mkdir(parents=True, exist_ok=True)
        model = build_dragnet(DragNetConfig.from_dict(payload["config"]))
        model.load_state_dict(payload["state_dict"])
        extra = {k: v for k, v in payload.items() if k not in ("format", "config", "state_dict")}
        save_checkpoint(target, model, extra)
    except PerceptionError as err:
        print(f"surgery: {err}", file=sys.stderr)
        return 1
    log = source.parent / "loss.csv"
    if log.exists():  # the loss curve goes on from the input's
        shutil.copyfile(log, run_dir / "loss.csv")
    config = payload["config"]
    print(
        f"{target}: step {payload.get('step', 0)}, small anchors "
        f"{config['small_anchor_ratios']} at scale {config['small_anchor_scale']}; resume with "
        f"dragline train --run-dir {run_dir} and a [model] table that sets them"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
