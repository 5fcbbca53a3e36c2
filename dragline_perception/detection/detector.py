"""The detector as the pipeline uses it: RGB images in, :class:`ImageDetections` out.

One :class:`Detector` wraps a loaded DragNet and one of three interchangeable backends that
run the network: ``eager`` (the torch module, on CUDA when asked and present), ``torchscript``
and ``opencv`` (the ONNX export in OpenCV's DNN module). Pre- and post-processing are shared,
so for the same weights every backend returns the same detections up to float rounding.

:func:`load_detector` is the one loader: the node, bag replay, the demo and the accuracy tools
all get their detector from a :class:`~dragline_perception.config.PipelineConfig` through it
(checkpoint, input size, threads, backend, score threshold). ``backend = "auto"`` builds the
candidates of :data:`AUTO_CANDIDATES`, times each on a batch of two images at the network's
input size and keeps the fastest; the timings stay on the detector (``backend_timings_ms``)
for the node's diagnostics. On a CPU the ONNX export in OpenCV's DNN module is usually about
three times faster than eager torch (DragNet at 300 px, one thread).
"""

from __future__ import annotations

import copy
import dataclasses
import tempfile
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from dragline_perception.config import PipelineConfig, cpu_threads
from dragline_perception.core.detections import ImageDetections
from dragline_perception.detection.model import DragNet, build_dragnet, load_model
from dragline_perception.detection.postprocess import (
    PostprocessSettings,
    ScoreCalibration,
    postprocess,
)
from dragline_perception.detection.preprocess import images_to_tensor
from dragline_perception.errors import ModelFileError

__all__ = [
    "AUTO_CANDIDATES",
    "BACKENDS",
    "BUNDLED_MODEL",
    "Detector",
    "load_calibration",
    "load_detector",
    "resolve_device",
]

BACKENDS = ("eager", "torchscript", "opencv")
AUTO_CANDIDATES = ("opencv", "eager")
"""What ``backend = "auto"`` tries. TorchScript is left out: on CPU it runs as fast as eager
but its export takes seconds more at every activation."""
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
        score_threshold: the lowest score post-processing keeps; None: the checkpoint's
            (0.01, for offline scoring at every operating point).
        calibration: per-class score calibration applied in post-processing (None: raw
            sigmoid scores).
    """

    def __init__(
        self,
        model: DragNet,
        backend: str = "eager",
        device: str = "auto",
        score_threshold: float | None = None,
        calibration: ScoreCalibration | None = None,
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.model = model.eval()
        self.backend = backend
        self.device = resolve_device(device) if backend == "eager" else torch.device("cpu")
        self.model.to(self.device)
        self.config = model.config
        self.settings = model.postprocess_settings()
        if score_threshold is not None:
            self.settings = dataclasses.replace(self.settings, score_threshold=score_threshold)
        if calibration is not None:
            self.settings = dataclasses.replace(self.settings, calibration=calibration)
        self.backend_timings_ms: dict[str, float] = {}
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

    @property
    def score_threshold(self) -> float:
        return self.settings.score_threshold

    def with_score_threshold(self, score_threshold: float) -> Detector:
        """This detector (the same loaded network and backend) with another threshold."""
        if score_threshold == self.settings.score_threshold:
            return self
        other = copy.copy(self)
        other.settings = dataclasses.replace(self.settings, score_threshold=score_threshold)
        return other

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


def _model(config: PipelineConfig) -> DragNet:
    path = config.model_file or BUNDLED_MODEL
    if config.model_file is None and not BUNDLED_MODEL.exists():
        raise ModelFileError(
            f"the bundled model {BUNDLED_MODEL} is not there (train it with 'dragline train', "
            "see dragline_perception/models/dragnet_bundled.toml); give a model_path"
        )
    model = load_model(path)
    size = config.input_size
    if size > 0 and size != model.config.input_size:
        # The SSD is fully convolutional: only the anchors change with the input size.
        resized = build_dragnet(dataclasses.replace(model.config, input_size=size))
        resized.load_state_dict(model.state_dict())
        model = resized
    return model.eval()


def _time_ms(detector: Detector, repeats: int = 3) -> float:
    side = detector.config.input_size
    images = [np.full((side, side, 3), 127, dtype=np.uint8)] * 2
    detector.raw_outputs(images)  # warm-up: first-run allocations, lazy initialisation
    start = time.perf_counter()
    for _ in range(repeats):
        detector.raw_outputs(images)
    return 1000.0 * (time.perf_counter() - start) / repeats


def load_calibration(config: PipelineConfig, num_classes: int) -> ScoreCalibration | None:
    """The score calibration ``config.score_calibration`` names (None for ``""``).

    ``"card"``: ``model_card.json`` beside the checkpoint (the bundled model's card for the
    bundled model), its calibrated safety operating point's calibration; a path: a JSON file
    that is such a card or holds ``slopes`` and ``intercepts``. Raises
    :class:`ModelFileError` naming the file when it is missing, unreadable or holds no
    calibration of ``num_classes`` classes.
    """
    import json

    name = config.score_calibration
    if not name:
        return None
    if name == "card":
        path = (config.model_file or BUNDLED_MODEL).with_name("model_card.json")
    else:
        path = Path(name)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ModelFileError(f"score_calibration: cannot read {path}: {err}") from err
    if isinstance(data, dict) and "held_out" in data:
        data = (data["held_out"].get("calibrated_safety_operating_point") or {}).get(
            "calibration"
        )
    try:
        calibration = ScoreCalibration.from_dict(data)
    except (TypeError, KeyError, ValueError) as err:
        raise ModelFileError(f"score_calibration: {path} holds no score calibration") from err
    if len(calibration.slopes) != num_classes:
        raise ModelFileError(
            f"score_calibration: {path} calibrates {len(calibration.slopes)} classes, the "
            f"model has {num_classes}"
        )
    return calibration


def load_detector(config: PipelineConfig) -> Detector:
    """The detector ``config`` names: its checkpoint (resized to ``input_size`` when set), on
    ``num_threads`` CPU threads, with the backend (``auto``: the fastest measured of
    :data:`AUTO_CANDIDATES`), ``score_calibration`` (:func:`load_calibration`) and
    ``score_threshold`` in post-processing.

    Raises :class:`ModelFileError` when the checkpoint cannot be read.
    """
    threads = cpu_threads(config.num_threads)
    torch.set_num_threads(threads)
    model = _model(config)
    calibration = load_calibration(config, len(model.config.class_names))
    if config.backend != "auto":
        return Detector(
            model, config.backend, config.device, config.score_threshold, calibration
        )
    import cv2

    cv2.setNumThreads(threads)
    timings: dict[str, float] = {}
    best: Detector | None = None
    for backend in AUTO_CANDIDATES:
        try:
            candidate = Detector(
                model, backend, config.device, config.score_threshold, calibration
            )
            timings[backend] = _time_ms(candidate)
        except (RuntimeError, ValueError, ImportError, cv2.error):
            continue  # a backend this machine cannot run (an export or OpenCV failure)
        if best is None or timings[backend] < timings[best.backend]:
            best = candidate
    if best is None:
        raise ModelFileError(f"no backend of {AUTO_CANDIDATES} could run {config.model_path!r}")
    best.backend_timings_ms = timings
    return best
