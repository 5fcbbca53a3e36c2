"""Camera messages -> RGB arrays: the one image decoder of the node and of bag replay.

:func:`decode_image` takes a ``sensor_msgs/Image`` or ``sensor_msgs/CompressedImage`` as any
object with the message's fields as attributes (an rclpy message, a rosbags one, an
``mcap_ros2`` one), so the live node and replay refuse and accept exactly the same frames.

Accepted ``Image`` encodings: ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8`` (8 bits per
channel; rows may be padded: ``step >= width * channels``). A ``CompressedImage`` is decoded by
OpenCV (JPEG, PNG, ...); its pixels are BGR, as ``compressed_image_transport`` writes them. The
result is always a ``(height, width, 3)`` uint8 RGB array, the pipeline's input convention.

A message that cannot be decoded raises :class:`ImageError` with a ``reason``:
``unknown_encoding``, ``size_mismatch`` (``data`` does not hold ``step * height`` bytes, a zero
size, or ``step`` too short) or ``undecodable_image`` (compressed data that is empty or that
OpenCV cannot read). The node counts refused frames by reason; replay skips raw frames it
refuses and stops at a compressed one it cannot decode (:mod:`dragline_perception.bags.replay`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dragline_perception.errors import PerceptionError

__all__ = ["COMPRESSED_TYPE", "ENCODINGS", "IMAGE_TYPE", "ImageError", "decode_image"]

ENCODINGS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}
"""Supported ``Image`` encodings and their channel counts (one byte each)."""

IMAGE_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_TYPE = "sensor_msgs/msg/CompressedImage"


class ImageError(PerceptionError, ValueError):
    """A camera message that cannot become an RGB image; ``reason`` is the counter's key."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


def _bytes(data: Any) -> np.ndarray:
    """A message's ``data`` (bytes, array.array, list or array) as a flat uint8 array."""
    if isinstance(data, np.ndarray):
        return np.asarray(data, dtype=np.uint8).reshape(-1)
    try:
        return np.frombuffer(data, dtype=np.uint8)
    except (TypeError, ValueError):
        return np.asarray(data, dtype=np.uint8).reshape(-1)


def _raw_to_rgb(msg: Any) -> np.ndarray:
    encoding = str(msg.encoding)
    channels = ENCODINGS.get(encoding)
    if channels is None:
        raise ImageError(
            f"encoding {encoding!r} is not supported (use one of {sorted(ENCODINGS)})",
            "unknown_encoding",
        )
    width, height, step = int(msg.width), int(msg.height), int(msg.step)
    data = _bytes(msg.data)
    if width <= 0 or height <= 0 or step < width * channels or data.size != step * height:
        raise ImageError(
            f"{width}x{height} {encoding} image with step {step} needs step >= "
            f"{width * channels} and {step * height} bytes of data, got {data.size}",
            "size_mismatch",
        )
    pixels = data.reshape(height, step)[:, : width * channels].reshape(height, width, channels)
    if encoding == "rgb8":
        return pixels.copy()
    if encoding == "mono8":
        return np.repeat(pixels, 3, axis=2)
    if encoding == "rgba8":
        return pixels[:, :, :3].copy()
    return np.ascontiguousarray(pixels[:, :, 2::-1])  # bgr8, bgra8: reverse B, G, R


def _compressed_to_rgb(msg: Any) -> np.ndarray:
    import cv2

    data = _bytes(msg.data)
    if data.size == 0:
        raise ImageError(
            f"compressed image (format {str(msg.format)!r}) has no data", "undecodable_image"
        )
    decoded = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if decoded is None:
        raise ImageError(
            f"compressed image (format {str(msg.format)!r}) does not decode: OpenCV cannot "
            f"read its {data.size} bytes",
            "undecodable_image",
        )
    return np.ascontiguousarray(decoded[:, :, ::-1])


def decode_image(msg: Any, *, compressed: bool) -> np.ndarray:
    """An ``Image`` (``compressed=False``) or ``CompressedImage`` -> ``(H, W, 3)`` uint8 RGB,
    a new array. Raises :class:`ImageError` with the reason."""
    return _compressed_to_rgb(msg) if compressed else _raw_to_rgb(msg)
