"""Images to network input: resize to the square input and scale to [-1, 1].

Input images are RGB uint8 ``(H, W, 3)`` arrays (the perception package's convention). The
scaling ``2 x / 255 - 1`` is MobileNet's. Boxes stay normalized, so the resize (which ignores
aspect ratio, as the TF OD API's fixed_shape_resizer does) needs no box change.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import torch

__all__ = ["images_to_tensor", "resize_for_network"]


def resize_for_network(image: np.ndarray, input_size: int) -> np.ndarray:
    """``(H, W, 3)`` uint8 -> ``(input_size, input_size, 3)`` uint8, bilinear."""
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"expected an RGB uint8 (H, W, 3) image, got {image.dtype} {image.shape}")
    if image.shape[0] == input_size and image.shape[1] == input_size:
        return image
    return cv2.resize(image, (input_size, input_size), interpolation=cv2.INTER_LINEAR)


def images_to_tensor(images: Sequence[np.ndarray], input_size: int) -> torch.Tensor:
    """A batch of RGB uint8 images -> ``(B, 3, S, S)`` float32 in [-1, 1]."""
    batch = np.stack([resize_for_network(image, input_size) for image in images])
    tensor = torch.from_numpy(batch).permute(0, 3, 1, 2).to(torch.float32)
    return tensor.mul_(2.0 / 255.0).sub_(1.0)
