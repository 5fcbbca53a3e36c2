"""Training batches: synthetic scenes or a labelled folder, augmented per batch, ready for torch.

Every batch is a pure function of ``(seed, step)``: a resumed run sees exactly the batches an
uninterrupted one would, and a loader worker can build batch ``step`` on its own. Per batch,
0 to ``max_augmentations_per_batch`` of the enabled augmentations are picked at random and
applied to every image of that batch (thesis 4.3.2), boxes transformed with the pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dragline_perception.data.annotations import ImageAnnotation
from dragline_perception.data.augment import AugmentationPolicy
from dragline_perception.detection.preprocess import images_to_tensor

__all__ = ["Batch", "FolderBatches", "SyntheticBatches", "scene_seed"]

# Namespaces of scene seeds: training scenes and held-out test scenes never share a seed.
TRAIN_STREAM = 0
HELD_OUT_STREAM = 1


def scene_seed(seed: int, stream: int, index: int) -> int:
    """A 32-bit scene seed for scene ``index`` of a stream (train or held-out)."""
    return int(np.random.SeedSequence([seed, stream, index]).generate_state(1)[0])


@dataclass
class Batch:
    """Images ``(B, 3, S, S)`` in [-1, 1], boxes (list of ``(G_i, 4)`` normalized xyxy)
    and labels (list of ``(G_i,)`` int64)."""

    images: torch.Tensor
    boxes: list[torch.Tensor]
    labels: list[torch.Tensor]
    augmentations: tuple[str, ...]


def _to_batch(
    samples: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    input_size: int,
    augmentations: tuple[str, ...],
) -> Batch:
    images, boxes, labels = [], [], []
    for image, pixel_boxes, sample_labels in samples:
        height, width = image.shape[:2]
        scale = np.array([width, height, width, height], dtype=np.float64)
        images.append(image)
        boxes.append(torch.as_tensor(pixel_boxes / scale, dtype=torch.float32).reshape(-1, 4))
        labels.append(torch.as_tensor(sample_labels, dtype=torch.int64).reshape(-1))
    return Batch(images_to_tensor(images, input_size), boxes, labels, augmentations)


class _AugmentedBatches(torch.utils.data.Dataset):
    """Batch ``first_step + i`` at index ``i``; subclasses supply the raw samples."""

    def __init__(
        self,
        seed: int,
        batch_size: int,
        input_size: int,
        policy: AugmentationPolicy,
        first_step: int,
        last_step: int,
    ) -> None:
        self.seed = seed
        self.batch_size = batch_size
        self.input_size = input_size
        self.policy = policy
        self.first_step = first_step
        self.last_step = last_step

    def __len__(self) -> int:
        return max(self.last_step - self.first_step, 0)

    def raw_sample(self, step: int, slot: int, rng: np.random.Generator) -> ImageAnnotation:
        raise NotImplementedError

    def __getitem__(self, index: int) -> Batch:
        step = self.first_step + index
        rng = np.random.default_rng([self.seed, TRAIN_STREAM, step, 7])
        names = self.policy.choose(rng)
        samples = []
        for slot in range(self.batch_size):
            image, annotation = self.raw_sample(step, slot, rng)
            image, boxes, labels = self.policy.apply(
                names, image, annotation.boxes, annotation.labels, rng
            )
            samples.append((image, boxes, labels))
        return _to_batch(samples, self.input_size, names)


class SyntheticBatches(_AugmentedBatches):
    """Batches of procedural scenes (:mod:`dragline_perception.data.synthetic`)."""

    def __init__(self, *args, scene_size: int = 300, scene_config=None, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        from dragline_perception.data import synthetic

        self._synthetic = synthetic
        self.scene_size = scene_size
        self.scene_config = scene_config or synthetic.SceneConfig()

    def raw_sample(self, step, slot, rng):
        index = step * self.batch_size + slot
        return self._synthetic.generate_scene(
            scene_seed(self.seed, TRAIN_STREAM, index),
            self.scene_size,
            self.scene_size,
            self.scene_config,
        )


class FolderBatches(_AugmentedBatches):
    """Batches drawn at random from a labelled folder: ``annotations/*.xml`` (LabelImg VOC)
    with images in ``images/`` (the layout ``dragline synth`` writes), or XML files next to
    their images."""

    def __init__(self, *args, folder: str | Path, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.folder = Path(folder)
        self.items = voc_folder_items(self.folder)
        if not self.items:
            raise FileNotFoundError(f"no VOC annotations (*.xml) found in {self.folder}")

    def raw_sample(self, step, slot, rng):
        annotation, image_path = self.items[int(rng.integers(len(self.items)))]
        return read_rgb(image_path), annotation


def voc_folder_items(folder: Path) -> list[tuple[ImageAnnotation, Path]]:
    """``(annotation, image path)`` of a labelled folder: ``annotations/*.xml`` with images in
    ``images/`` (what ``dragline synth`` writes), or XML files next to their images."""
    from dragline_perception.data.voc import read_voc_folder

    xml_dir, image_dir = folder / "annotations", folder / "images"
    if not xml_dir.is_dir():
        xml_dir = image_dir = folder
    return [(a, image_dir / a.filename) for a in read_voc_folder(xml_dir)]


def read_rgb(path: Path) -> np.ndarray:
    """An image file as RGB uint8 ``(H, W, 3)``; a clear error when it cannot be read."""
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise FileNotFoundError(f"cannot read image {path}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
