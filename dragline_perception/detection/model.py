"""DragNet: MobileNetV1 + SSD, wired from its parts (thesis 4.4.7, Figure 4.11).

``DragNet.forward`` maps a ``(B, 3, S, S)`` batch in [-1, 1] to raw outputs; training goes to
:meth:`DragNet.compute_loss`, inference to :meth:`DragNet.detect`. :func:`build_dragnet`
holds the defaults; :func:`save_checkpoint` / :func:`load_model` keep the config with the
weights so a file rebuilds its own model.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from torch import nn

from dragline_perception.detection.anchors import anchors_per_layer, generate_anchors
from dragline_perception.detection.backbone import MobileNetV1, SsdExtraLayers
from dragline_perception.detection.box_coding import BoxCoder
from dragline_perception.detection.boxes import corners_to_centres
from dragline_perception.detection.config import DragNetConfig
from dragline_perception.detection.heads import MultiboxHead
from dragline_perception.detection.losses import LossTerms, ssd_loss
from dragline_perception.detection.matching import Matcher
from dragline_perception.detection.postprocess import PostprocessSettings, postprocess
from dragline_perception.errors import ModelFileError
from dragline_sim.files import atomic_path

__all__ = [
    "DragNet",
    "build_dragnet",
    "feature_map_sizes",
    "load_model",
    "save_checkpoint",
]

CHECKPOINT_FORMAT = "dragnet-v1"


def feature_map_sizes(input_size: int) -> list[int]:
    """Cells per side of the six SSD maps: strides 16 and 32, then four 3x3 stride-2 layers."""

    def down(size: int) -> int:  # 3x3 kernel, stride 2, padding 1
        return (size - 1) // 2 + 1

    size = input_size
    for _ in range(4):  # first conv + blocks 2, 4, 6 halve: stride 16 after block 11
        size = down(size)
    sizes = [size, down(size)]
    for _ in range(4):
        sizes.append(down(sizes[-1]))
    return sizes


class DragNet(nn.Module):
    """SSD with an injected backbone, extra layers and head."""

    def __init__(
        self,
        config: DragNetConfig,
        backbone: nn.Module,
        extras: nn.Module,
        head: MultiboxHead,
        matcher: Matcher,
        coder: BoxCoder,
    ) -> None:
        super().__init__()
        self.config = config
        self.backbone = backbone
        self.extras = extras
        self.head = head
        self.matcher = matcher
        self.coder = coder
        anchors = generate_anchors(
            feature_map_sizes(config.input_size),
            config.aspect_ratios,
            config.min_scale,
            config.max_scale,
            config.small_anchor_scale,
            config.small_anchor_ratios,
        )
        self.register_buffer("anchors", anchors, persistent=False)

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(B, 3, S, S)`` -> box codes ``(B, A, 4)`` and class logits ``(B, A, C)``."""
        size = self.config.input_size
        if images.ndim != 4 or images.shape[1:] != (3, size, size):
            raise ValueError(f"expected a (B, 3, {size}, {size}) batch, got {tuple(images.shape)}")
        maps = self.backbone(images)
        maps = maps + self.extras(maps[-1])
        return self.head(maps)

    def targets(
        self, gt_boxes: Sequence[torch.Tensor], gt_labels: Sequence[torch.Tensor]
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per anchor class targets ``(B, A)`` (-1 background, -2 ignored) and codes ``(B, A, 4)``.

        ``gt_boxes[i]`` is ``(G_i, 4)`` normalized xyxy, ``gt_labels[i]`` ``(G_i,)`` class ids.
        """
        labels_out, codes_out = [], []
        anchors = self.anchors
        for boxes, labels in zip(gt_boxes, gt_labels, strict=True):
            match = self.matcher(boxes, anchors)
            positive = match >= 0
            anchor_labels = torch.where(
                positive, labels[match.clamp(min=0)] if len(labels) else match, match
            )
            codes = torch.zeros_like(anchors)
            if positive.any():
                matched = corners_to_centres(boxes[match[positive]])
                codes[positive] = self.coder.encode(matched, anchors[positive])
            labels_out.append(anchor_labels)
            codes_out.append(codes)
        return torch.stack(labels_out), torch.stack(codes_out)

    def compute_loss(
        self,
        outputs: tuple[torch.Tensor, torch.Tensor],
        gt_boxes: Sequence[torch.Tensor],
        gt_labels: Sequence[torch.Tensor],
    ) -> LossTerms:
        """Eq. 4.23 for a batch of raw outputs and its ground truth."""
        box_codes, class_logits = outputs
        target_labels, target_codes = self.targets(gt_boxes, gt_labels)
        cfg = self.config
        return ssd_loss(
            class_logits,
            box_codes,
            target_labels.to(class_logits.device),
            target_codes.to(box_codes.device),
            localization_weight=cfg.localization_weight,
            classification_weight=cfg.classification_weight,
            negatives_per_positive=cfg.negatives_per_positive,
            min_negatives=cfg.min_negatives,
        )

    def postprocess_settings(self) -> PostprocessSettings:
        cfg = self.config
        return PostprocessSettings(
            cfg.score_threshold, cfg.nms_iou_threshold, cfg.max_detections,
            cfg.max_detections_per_class,
        )

    @torch.no_grad()
    def detect(
        self, images: torch.Tensor, settings: PostprocessSettings | None = None
    ) -> list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
        """Per image ``(boxes normalized xyxy, scores, labels)``; see :func:`postprocess`."""
        box_codes, class_logits = self(images)
        return postprocess(
            box_codes.cpu(), class_logits.cpu(), self.anchors.cpu(), self.coder,
            settings or self.postprocess_settings(),
        )


def build_dragnet(config: DragNetConfig | None = None) -> DragNet:
    """A DragNet with freshly initialised weights, built from ``config`` (thesis defaults)."""
    cfg = config or DragNetConfig()
    common = dict(
        width_multiplier=cfg.width_multiplier,
        min_depth=cfg.min_depth,
        activation=cfg.activation,
        bn_decay=cfg.bn_decay,
        bn_eps=cfg.bn_eps,
    )
    backbone = MobileNetV1(**common)
    extras = SsdExtraLayers(backbone.out_channels[-1], **common)
    head = MultiboxHead(
        backbone.out_channels + extras.out_channels,
        anchors_per_layer(
            len(feature_map_sizes(cfg.input_size)), cfg.aspect_ratios, cfg.small_anchor_ratios
        ),
        cfg.num_classes,
    )
    matcher = Matcher(cfg.similarity, cfg.match_threshold, cfg.unmatched_threshold)
    return DragNet(cfg, backbone, extras, head, matcher, BoxCoder(cfg.box_scale_factors))


def save_checkpoint(path: str | Path, model: DragNet, extra: dict[str, Any] | None = None):
    """Write config + weights (+ ``extra``, e.g. optimizer state and step) atomically."""
    path = Path(path)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": model.config.to_dict(),
        "state_dict": model.state_dict(),
        **(extra or {}),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def read_checkpoint(path: str | Path, map_location: str = "cpu") -> dict[str, Any]:
    """The raw checkpoint dictionary, with a clear error for a file that is not one."""
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except FileNotFoundError:
        raise ModelFileError(f"model file {path} does not exist") from None
    except Exception as err:  # torch raises several unrelated types for a damaged file
        raise ModelFileError(f"cannot read model file {path}: {err}") from err
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ModelFileError(f"{path} is not a DragNet checkpoint (format {CHECKPOINT_FORMAT})")
    return payload


def load_model(path: str | Path, device: str = "cpu") -> DragNet:
    """Rebuild the model a checkpoint describes and load its weights, in eval mode."""
    payload = read_checkpoint(path)
    config = DragNetConfig.from_dict(payload["config"])
    model = build_dragnet(config)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as err:
        raise ModelFileError(f"{path}: weights do not fit its config: {err}") from err
    return model.to(device).eval()
