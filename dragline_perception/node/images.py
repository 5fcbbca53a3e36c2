"""Camera messages <-> RGB arrays, with the reasons a frame is refused (no cv_bridge here).

Accepted ``sensor_msgs/Image`` encodings: ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``
(8 bits per channel; rows may be padded: ``step >= width * channels``). A
``sensor_msgs/CompressedImage`` is decoded by OpenCV (JPEG, PNG, ...). The result is always
a ``(height, width, 3)`` uint8 RGB array, the pipeline's input convention.

A frame that cannot be used raises :class:`BadFrame` with a ``reason`` the node counts:
``unknown_encoding``, ``size_mismatch`` (``data`` does not hold ``step * height`` bytes, a
zero size, or ``step`` too short) and ``undecodable_image`` (compressed data OpenCV cannot read).
"""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Header

from dragline_perception.errors import PerceptionError

__all__ = ["ENCODINGS", "BadFrame", "compressed_to_rgb", "image_to_rgb", "rgb_to_image"]

ENCODINGS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}
"""Supported encodings and their channel counts (one byte each)."""


class BadFrame(PerceptionError, ValueError):
    """A camera message that cannot become an RGB image; ``reason`` is the counter's key."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


def image_to_rgb(msg: Image) -> np.ndarray:
    """``sensor_msgs/Image`` -> ``(H, W, 3)`` uint8 RGB (a copy). Raises :class:`BadFrame`."""
    channels = ENCODINGS.get(msg.encoding)
    if channels is None:
        raise BadFrame(
            f"encoding {msg.encoding!r} is not supported (use one of {sorted(ENCODINGS)})",
            "unknown_encoding",
        )
    width, height, step = int(msg.width), int(msg.height), int(msg.step)
    size = len(msg.data)
    if width <= 0 or height <= 0 or step < width * channels or size != step * height:
        raise BadFrame(
            f"{width}x{height} {msg.encoding} image with step {step} needs step >= "
            f"{width * channels} and {step * height} bytes of data, got {size}",
            "size_mismatch",
        )
    rows = np.frombuffer(msg.data, dtype=np.uint8).reshape(height, step)
    pixels = rows[:, : width * channels].reshape(height, width, channels)
    if msg.encoding == "rgb8":
        return pixels.copy()
    if msg.encoding == "mono8":
        return np.repeat(pixels, 3, axis=2)
    if msg.encoding == "rgba8":
        return pixels[:, :, :3].copy()
    return np.ascontiguousarray(pixels[:, :, 2::-1])  # bgr8, bgra8: reverse B, G, R


def compressed_to_rgb(msg: CompressedImage) -> np.ndarray:
    """``sensor_msgs/CompressedImage`` -> ``(H, W, 3)`` uint8 RGB. Raises :class:`BadFrame`."""
    import cv2

    data = np.frombuffer(msg.data, dtype=np.uint8)
    decoded = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if decoded is None:
        raise BadFrame(
            f"cannot decode {data.size} bytes of compressed image (format {msg.format!r})",
            "undecodable_image",
        )
    return np.ascontiguousarray(decoded[:, :, ::-1])


def rgb_to_image(rgb: np.ndarray, header: Header) -> Image:
    """``(H, W, 3)`` uint8 RGB -> ``sensor_msgs/Image`` ``rgb8`` with ``header``."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 image, got {rgb.dtype} {rgb.shape}")
    height, width = rgb.shape[:2]
    msg = Image(header=header, height=height, width=width, encoding="rgb8", step=3 * width)
    msg.data = np.ascontiguousarray(rgb).tobytes()
    return msg
