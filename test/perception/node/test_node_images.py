"""Camera messages -> RGB arrays (the refusal reasons the node counts), and the debug image."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Header

from dragline_perception import results
from dragline_perception.node.debug_image import render_debug_image
from dragline_perception.node.images import (
    BadFrame,
    compressed_to_rgb,
    image_to_rgb,
    rgb_to_image,
)

RNG = np.random.default_rng(0)
RGB = RNG.integers(0, 256, size=(6, 5, 3), dtype=np.uint8)


def _image(pixels: np.ndarray, encoding: str, pad: int = 0) -> Image:
    height, width = pixels.shape[:2]
    rows = pixels.reshape(height, -1)
    padded = np.concatenate([rows, np.zeros((height, pad), np.uint8)], axis=1)
    msg = Image(height=height, width=width, encoding=encoding, step=padded.shape[1])
    msg.data = padded.tobytes()
    return msg


@pytest.mark.parametrize(
    ("encoding", "pixels"),
    [
        ("rgb8", RGB),
        ("bgr8", RGB[:, :, ::-1]),
        ("rgba8", np.dstack([RGB, np.full(RGB.shape[:2], 7, np.uint8)])),
        ("bgra8", np.dstack([RGB[:, :, ::-1], np.full(RGB.shape[:2], 7, np.uint8)])),
    ],
)
@pytest.mark.parametrize("pad", [0, 3])
def test_colour_encodings_become_rgb(encoding, pixels, pad):
    out = image_to_rgb(_image(np.ascontiguousarray(pixels), encoding, pad))
    assert out.dtype == np.uint8 and out.shape == RGB.shape
    np.testing.assert_array_equal(out, RGB)


def test_mono8_is_repeated_to_three_channels():
    grey = RGB[:, :, 0].copy()
    out = image_to_rgb(_image(grey[:, :, None], "mono8"))
    np.testing.assert_array_equal(out, np.repeat(grey[:, :, None], 3, axis=2))


def test_rgb_to_image_round_trip():
    header = Header(frame_id="cam")
    msg = rgb_to_image(RGB, header)
    assert (msg.encoding, msg.step, msg.width, msg.height) == ("rgb8", 15, 5, 6)
    np.testing.assert_array_equal(image_to_rgb(msg), RGB)


def test_unknown_encoding_is_refused():
    with pytest.raises(BadFrame, match="encoding 'yuv422' is not supported") as err:
        image_to_rgb(_image(RGB, "yuv422"))
    assert err.value.reason == "unknown_encoding"


@pytest.mark.parametrize("change", ["short_data", "short_step", "zero_size"])
def test_size_mismatch_is_refused(change):
    msg = _image(RGB, "rgb8")
    if change == "short_data":
        msg.data = bytes(msg.data)[:-1]
    elif change == "short_step":
        msg.step = 14
    else:
        msg.width = 0
    with pytest.raises(BadFrame) as err:
        image_to_rgb(msg)
    assert err.value.reason == "size_mismatch"


def test_compressed_png_decodes_and_garbage_is_refused():
    ok, png = cv2.imencode(".png", RGB[:, :, ::-1])
    assert ok
    msg = CompressedImage(format="png")
    msg.data = png.tobytes()
    np.testing.assert_array_equal(compressed_to_rgb(msg), RGB)
    msg.data = b"\x00not an image"
    with pytest.raises(BadFrame) as err:
        compressed_to_rgb(msg)
    assert err.value.reason == "undecodable_image"


def test_empty_compressed_image_is_refused():
    msg = CompressedImage(format="jpeg")
    with pytest.raises(BadFrame, match="has no data") as err:
        compressed_to_rgb(msg)
    assert err.value.reason == "undecodable_image"


def _record(camera: str) -> results.DetectionArray:
    box = results.Detection(3, "Bucket", 0.9, xmin=0.25, ymin=0.25, xmax=0.75, ymax=0.75)
    return results.DetectionArray(results.Header(1, camera), camera, (box,))


def test_debug_image_draws_boxes_side_by_side():
    left = np.zeros((120, 160, 3), np.uint8)
    right = np.zeros((120, 160, 3), np.uint8)
    obj = results.MatchedObject(
        3, "Bucket", _record("left").detections[0], _record("right").detections[0],
        iou=0.9, left_angle_rad=1.2, right_angle_rad=1.3, range_m=42.0, range_sigma_m=0.5,
        perpendicular_distance_m=40.0,
    )
    matched = results.MatchedObjectArray(results.Header(1, "rig"), (obj,))
    canvas = render_debug_image(left, right, _record("left"), _record("right"), matched)
    assert canvas.shape == (120, 320, 3) and canvas.dtype == np.uint8
    # The box edge of each panel is drawn (column 40 of the left, 200 of the whole image).
    assert canvas[60, 40].any() and canvas[60, 200].any()
    assert not canvas[60, 100].any()  # inside the box: untouched
    single = render_debug_image(left, None, _record("left"), None)
    assert single.shape == (120, 320, 3) and not single[:, 160:].any()
    with pytest.raises(ValueError, match="at least one image"):
        render_debug_image(None, None, None, None)
