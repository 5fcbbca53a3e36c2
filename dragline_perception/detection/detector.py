"""The detector as the pipeline uses it: RGB images in, :class:`ImageDetections` out.

One :class:`Detector` wraps a loaded DragNet and one of three interchangeable backends that
run the network: ``eager`` (the torch module, on CUDA when asked and present), ``torchscript``
and ``opencv`` (the ONNX export in OpenCV's DNN module). Pre- and post-processing are shared,
so for the same weights every backend returns the same detections up to float rounding.
"""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from dragline_perception.data.annotations import ImageDetections
from dragline_perception.detection.model import DragNet, load_model
from dragline_perception.detection.postprocess import PostprocessSettings, postprocess
from dragline_perception.detection.preprocess import images_to_tensor

__all__ = ["BACKENDS", "BUNDLED_MODEL", "Detector", "resolve_device"]

BACKENDS = ("eager", "torchscript", "opencv")
BUNDLED_MODEL = Path(__file__).resolve().parent.parent / "models" / "dragnet.pt"


def resolve_device(name: str) -> torch.device:
    """``auto`` -> CUDA when available, else CPU; ``cpu``; ``cuda`` (error when absent)."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' requested but CUDA is not available; use 'auto' or 'cpu'")
    if name not in ("cpu", "cuda"):
        raise ValueError(f"device must be 'auto', 'cpu' or 'cuda', got {name!r}")
    return torch.device(name)


class Detector:
    """Batched detection with a chosen backend.

    Args:
        model: a DragNet (its config gives input size, anchors and post-processing).
        backend: one of :data:`BACKENDS`.
        device: for ``eager``: ``auto``, ``cpu`` or ``cuda``.
    """

    def __init__(self, model: DragNet, backend: str = "eager", device: str = "auto") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.model = model.eval()
        self.backend = backend
        self.device = resolve_device(device) if backend == "eager" else torch.device("cpu")
        self.model.to(self.device)
        self.config = model.config
        self.settings = model.postprocess_settings()
        self._anchors = model.anchors.detach().cpu()
        self._run = self._make_runner()

    @classmethod
    def from_file(
        cls, path: str | Path | None = None, backend: str = "eager", device: str = "auto"
    ) -> Detector:
        """Load a checkpoint (the bundled model when ``path`` is None)."""
        return cls(load_model(path or BUNDLED_MODEL), backend, device)

    @property
    def class_names(self) -> tuple[str, ...]:
        return self.config.class_names

    def _make_runner(self):
        if self.backend == "eager":
            model = self.model

            def run(batch: torch.Tensor):
                with torch.no_grad():
                    codes, logits = model(batch.to(self.device))
                return codes.cpu(), logits.cpu()

            return run
        from dragline_perception.detection.export import export_onnx, export_torchscript

        workdir = Path(tempfile.mkdtemp(prefix="dragnet-export-"))
        if self.backend == "torchscript":
            path = export_torchscript(self.model, workdir / "m.ts")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)  # torch.jit is deprecated
                module = torch.jit.load(str(path))

            def run(batch: torch.Tensor):
                with torch.no_grad():
                    return module(batch)

            return run
        import cv2

        net = cv2.dnn.readNetFromONNX(str(export_onnx(self.model, workdir / "m.onnx")))
        names = net.getUnconnectedOutLayersNames()

        def run(batch: torch.Tensor):
            net.setInput(batch.numpy())
            outs = dict(zip(names, net.forward(names), strict=True))
            return torch.from_numpy(outs["box_codes"]), torch.from_numpy(outs["class_logits"])

        return run

    def raw_outputs(self, images: Sequence[np.ndarray]) -> tuple[torch.Tensor, torch.Tensor]:
        """Network outputs for a batch of RGB uint8 images (any sizes)."""
        return self._run(images_to_tensor(images, self.config.input_size))

    def detect(
        self, images: Sequence[np.ndarray], settings: PostprocessSettings | None = None
    ) -> list[ImageDetections]:
        """Detections per image, boxes in that image's pixels, best score first."""
        if len(images) == 0:
            return []
        codes, logits = self.raw_outputs(images)
        results = postprocess(codes, logits, self._anchors, self.model.coder,
                              settings or self.settings)
        out = []
        for image, (boxes, scores, labels) in zip(images, results, strict=True):
            height, width = image.shape[:2]
            scale = np.array([width, height, width, height], dtype=np.float64)
            out.append(ImageDetections(boxes.numpy() * scale, scores.numpy(), labels.numpy()))
        return out
