"""Camera messages <-> RGB arrays for the node, with the reasons a frame is refused (no cv_bridge).

Decoding is :func:`dragline_perception.images.decode_image`, the one decoder replay uses too:
accepted ``sensor_msgs/Image`` encodings are ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``
(rows may be padded: ``step >= width * channels``); a ``sensor_msgs/CompressedImage`` is decoded
by OpenCV (JPEG, PNG, ...). The result is always a ``(height, width, 3)`` uint8 RGB array.

A frame that cannot be used raises :class:`BadFrame` (the shared ``ImageError``) with a
``reason`` the node counts: ``unknown_encoding``, ``size_mismatch`` (``data`` does not hold
``step * height`` bytes, a zero size, or ``step`` too short) and ``undecodable_image``
(compressed data that is empty or that OpenCV cannot read).
"""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Header

from dragline_perception.images import ENCODINGS, decode_image
from dragline_perception.images import ImageError as BadFrame

__all__ = ["ENCODINGS", "BadFrame", "compressed_to_rgb", "image_to_rgb", "rgb_to_image"]


def image_to_rgb(msg: Image) -> np.ndarray:
    """``sensor_msgs/Image`` -> ``(H, W, 3)`` uint8 RGB (a copy). Raises :class:`BadFrame`."""
    return decode_image(msg, compressed=False)


def compressed_to_rgb(msg: CompressedImage) -> np.ndarray:
    """``sensor_msgs/CompressedImage`` -> ``(H, W, 3)`` uint8 RGB. Raises :class:`BadFrame`."""
    return decode_image(msg, compressed=True)


def rgb_to_image(rgb: np.ndarray, header: Header) -> Image:
    """``(H, W, 3)`` uint8 RGB -> ``sensor_msgs/Image`` ``rgb8`` with ``header``."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 image, got {rgb.dtype} {rgb.shape}")
    height, width = rgb.shape[:2]
    msg = Image(header=header, height=height, width=width, encoding="rgb8", step=3 * width)
    msg.data = np.ascontiguousarray(rgb).tobytes()
    return msg
