"""The training loop: RMSProp with Table 4.3's schedule, checkpoints, resume, loss log and plot.

A run folder holds ``config.toml`` (model + train tables, as run), ``checkpoint.pt`` (weights,
optimizer, step; rewritten every ``checkpoint_every`` steps), ``loss.csv`` (one row per
``log_every`` steps), ``loss.png`` and, at the end, ``model.pt`` (weights with re-estimated
batch-norm statistics, what the node and evaluation load). Running again on the same folder
resumes from ``checkpoint.pt`` up to ``steps``.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from dragline_perception.data.augment import AugmentationPolicy
from dragline_perception.detection.config import DragNetConfig
from dragline_perception.detection.model import (
    DragNet,
    build_dragnet,
    load_model,
    read_checkpoint,
    save_checkpoint,
)
from dragline_perception.errors import ConfigError, ModelFileError
from dragline_perception.training.batches import FolderBatches, SyntheticBatches
from dragline_perception.training.config import TrainConfig
from dragline_sim.files import atomic_path, write_text

__all__ = ["TrainResult", "recalibrate_batch_norm", "train", "write_run_config"]

LOSS_COLUMNS = ("step", "total", "classification", "localization", "positives", "lr", "seconds")


@dataclass(frozen=True)
class TrainResult:
    run_dir: Path
    model_path: Path
    steps: int
    first_loss: float
    last_loss: float
    seconds: float


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device = 'cuda' but no CUDA device is available; use 'auto' or 'cpu'")
    return torch.device(name)


def make_optimizer(model: nn.Module, cfg: TrainConfig) -> torch.optim.Optimizer:
    """RMSProp; the L2 weight (Table 4.2) applies to convolution kernels only, not to batch
    norm or biases."""
    kernels = [p for p in model.parameters() if p.ndim > 1]
    others = [p for p in model.parameters() if p.ndim <= 1]
    return torch.optim.RMSprop(
        [
            {"params": kernels, "weight_decay": cfg.weight_decay},
            {"params": others, "weight_decay": 0.0},
        ],
        lr=cfg.learning_rate,
        alpha=cfg.rms_decay,
        eps=cfg.rms_epsilon,
        momentum=cfg.momentum,
    )


def learning_rate(cfg: TrainConfig, step: int) -> float:
    """Staircase exponential decay, ``lr * factor ** floor(step / decay_steps)``, times
    ``lr_cooldown_factor`` from ``lr_cooldown_step`` on (when that is set)."""
    rate = cfg.learning_rate * cfg.lr_decay_factor ** (step // cfg.lr_decay_steps)
    if cfg.lr_cooldown_step and step >= cfg.lr_cooldown_step:
        rate *= cfg.lr_cooldown_factor
    return rate


def write_run_config(path: Path, model_cfg: DragNetConfig, cfg: TrainConfig) -> None:
    """Both tables as TOML (written by hand: the standard library reads TOML but cannot write)."""

    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = ["# DragNet training run: the model and train tables as run."]
    for table, data in (("model", model_cfg.to_dict()), ("train", cfg.to_dict())):
        lines.append(f"\n[{table}]")
        lines.extend(f"{key} = {value(val)}" for key, val in data.items())
    write_text(path, "\n".join(lines) + "\n")


@torch.no_grad()
def recalibrate_batch_norm(model: nn.Module, batches, device: torch.device) -> int:
    """Re-estimate every batch norm's running mean and variance as a plain average over
    ``batches`` (train-mode forward passes, no weight change). Returns batches used."""
    norms = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    saved = [m.momentum for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative average
    was_training = model.training
    model.train()
    used = 0
    for batch in batches:
        model(batch.images.to(device))
        used += 1
    for m, momentum in zip(norms, saved, strict=True):
        m.momentum = momentum
    model.train(was_training)
    return used


def _batches(
    cfg: TrainConfig,
    model_cfg: DragNetConfig,
    first: int,
    last: int,
    seed: int,
    augment: bool = True,
):
    if augment:
        policy = AugmentationPolicy(cfg.augmentations, cfg.max_augmentations_per_batch)
    else:
        policy = AugmentationPolicy((), 0)
    common = dict(
        seed=seed,
        batch_size=cfg.batch_size,
        input_size=model_cfg.input_size,
        policy=policy,
        first_step=first,
        last_step=last,
    )
    if cfg.data == "synthetic":
        dataset = SyntheticBatches(**common, scene_size=cfg.scene_size)
    else:
        dataset = FolderBatches(**common, folder=cfg.data)
    return torch.utils.data.DataLoader(
        dataset,
        batch_size=None,
        shuffle=False,
        num_workers=cfg.loader_workers,
        collate_fn=lambda batch: batch,
        prefetch_factor=4 if cfg.loader_workers else None,
    )


def _plot_loss(csv_path: Path, png_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with csv_path.open() as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return
    steps = [int(r["step"]) for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4))
    for key in ("total", "classification", "localization"):
        ax.plot(steps, [float(r[key]) for r in rows], label=key)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss per positive anchor (eq. 4.23)")
    ax.set_title("DragNet training loss")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with atomic_path(png_path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def train(
    cfg: TrainConfig,
    model_cfg: DragNetConfig,
    run_dir: str | Path,
    progress: bool = True,
    on_log: Callable[[dict], None] | None = None,
) -> TrainResult:
    """Train (or resume) a DragNet in ``run_dir``; see the module docstring for the files."""
    from tqdm import tqdm

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    device = pick_device(cfg.device)
    torch.manual_seed(cfg.seed)
    model = build_dragnet(model_cfg)
    optimizer = make_optimizer(model, cfg)
    checkpoint_path = run_dir / "checkpoint.pt"
    csv_path = run_dir / "loss.csv"
    start_step, elapsed = 0, 0.0
    if checkpoint_path.exists():
        payload = read_checkpoint(checkpoint_path)
        if DragNetConfig.from_dict(payload["config"]) != model_cfg:  # older files lack new keys
            raise ModelFileError(
                f"{checkpoint_path} was trained with another model config; use a new run "
                "folder or the same config"
            )
        model.load_state_dict(payload["state_dict"])
        optimizer.load_state_dict(payload["optimizer"])
        start_step = int(payload["step"])
        elapsed = float(payload.get("seconds", 0.0))
    model.to(device).train()
    write_run_config(run_dir / "config.toml", model_cfg, cfg)
    new_log = not csv_path.exists() or start_step == 0
    log = csv_path.open("w" if new_log else "a", newline="")
    writer = csv.writer(log)
    if new_log:
        writer.writerow(LOSS_COLUMNS)
    first_loss = last_loss = float("nan")
    step = start_step
    started = time.perf_counter() - elapsed
    try:
        loader = _batches(cfg, model_cfg, start_step, cfg.steps, cfg.seed)
        bar = tqdm(
            loader, total=len(loader), initial=0, desc="train", unit="step", disable=not progress
        )
        for batch in bar:
            lr = learning_rate(cfg, step)
            for group in optimizer.param_groups:
                group["lr"] = lr
            outputs = model(batch.images.to(device))
            terms = model.compute_loss(
                outputs, [b.to(device) for b in batch.boxes], [x.to(device) for x in batch.labels]
            )
            optimizer.zero_grad(set_to_none=True)
            terms.total.backward()
            optimizer.step()
            step += 1
            last_loss = float(terms.total.detach())
            if first_loss != first_loss:
                first_loss = last_loss
            if not torch.isfinite(terms.total):
                raise FloatingPointError(
                    f"loss became {last_loss} at step {step}; lower learning_rate"
                )
            if step % cfg.log_every == 0 or step == cfg.steps:
                row = {
                    "step": step,
                    "total": last_loss,
                    "classification": float(terms.classification.detach()),
                    "localization": float(terms.localization.detach()),
                    "positives": terms.num_positives,
                    "lr": lr,
                    "seconds": round(time.perf_counter() - started, 3),
                }
                writer.writerow([row[c] for c in LOSS_COLUMNS])
                log.flush()
                bar.set_postfix(loss=f"{last_loss:.3f}")
                if on_log:
                    on_log(row)
            if step % cfg.checkpoint_every == 0 or step == cfg.steps:
                _save(checkpoint_path, model, optimizer, step, time.perf_counter() - started)
    finally:
        log.close()
    seconds = time.perf_counter() - started
    _plot_loss(csv_path, run_dir / "loss.png")
    model_path = run_dir / "model.pt"
    finalize(model, cfg, model_cfg, device, model_path, step, seconds)
    return TrainResult(run_dir, model_path, step, first_loss, last_loss, seconds)


def _save(path: Path, model: DragNet, optimizer, step: int, seconds: float) -> None:
    save_checkpoint(
        path,
        model,
        {"optimizer": optimizer.state_dict(), "step": step, "seconds": seconds},
    )


def finalize(model, cfg, model_cfg, device, model_path: Path, step: int, seconds: float) -> None:
    """Re-estimate batch-norm statistics on fresh batches and write the inference model."""
    import copy

    final = copy.deepcopy(model)
    if cfg.bn_recalibration_batches:
        first = 10**7  # batches no training step uses, without augmentation (as at test time)
        loader = _batches(
            cfg, model_cfg, first, first + cfg.bn_recalibration_batches, cfg.seed, augment=False
        )
        recalibrate_batch_norm(final, loader, device)
    final.eval()
    save_checkpoint(model_path, final, {"step": step, "seconds": seconds})
    load_model(model_path)  # fails loudly now rather than in the node later
