"""Export DragNet to ONNX and TorchScript, and check the export against eager.

Both exports hold the network only (images in, raw box codes and class logits out); decoding
and NMS stay in :mod:`postprocess`, shared by every backend, so all give the same detections.
The ONNX file runs in OpenCV's DNN module (:class:`detector.OpenCvDnnBackend`).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import torch

from dragline_perception.detection.model import DragNet
from dragline_sim.files import atomic_path

__all__ = ["export_onnx", "export_torchscript", "max_output_difference"]

ONNX_OPSET = 17
INPUT_NAME = "images"
OUTPUT_NAMES = ("box_codes", "class_logits")


def _example(model: DragNet, batch: int) -> torch.Tensor:
    size = model.config.input_size
    return torch.zeros(batch, 3, size, size)


def export_onnx(model: DragNet, path: str | Path, batch: int = 2) -> Path:
    """Write an ONNX graph with a dynamic batch dimension (example batch ``batch``)."""
    path = Path(path)
    model = model.eval()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # tracer warnings about the shape check in forward
        torch.onnx.export(
            model,
            (_example(model, batch),),
            str(path),
            dynamo=False,
            input_names=[INPUT_NAME],
            output_names=list(OUTPUT_NAMES),
            dynamic_axes={INPUT_NAME: {0: "batch"}, **{n: {0: "batch"} for n in OUTPUT_NAMES}},
            opset_version=ONNX_OPSET,
        )
    return path


def export_torchscript(model: DragNet, path: str | Path, batch: int = 2) -> Path:
    """Write a traced TorchScript module (``torch.jit.load`` reads it without this package)."""
    path = Path(path)
    model = model.eval()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")
        traced = torch.jit.trace(model, _example(model, batch))
    with atomic_path(path) as tmp:
        traced.save(str(tmp))
    return path


def max_output_difference(
    reference: tuple[torch.Tensor, torch.Tensor], other: tuple[torch.Tensor, torch.Tensor]
) -> float:
    """Largest absolute difference between two backends' ``(box_codes, class_logits)``."""
    return max(
        float((torch.as_tensor(a) - torch.as_tensor(b)).abs().max())
        for a, b in zip(reference, other, strict=True)
    )
