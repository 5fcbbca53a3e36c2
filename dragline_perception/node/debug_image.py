"""The node's annotated debug image: left and right frames side by side, boxes and ranges drawn.

Drawn from the results (:mod:`dragline_perception.results`), so it shows exactly what
the node published. Boxes are in normalized coordinates, scaled here to each image's pixels;
a matched object's box gets ``label range m`` (or ``label no range``), the others
``label score``. A missing camera (single-camera mode) is a black panel of the other's size.
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Sequence

import cv2
import numpy as np

from dragline_perception.results import Detection, DetectionArray, MatchedObjectArray

__all__ = ["draw_detections", "render_debug_image"]

_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _colour(class_id: int) -> tuple[int, int, int]:
    hue = (class_id * 0.618033988749895) % 1.0  # same hues as the live markers
    r, g, b = colorsys.hsv_to_rgb(hue, 0.85, 1.0)
    return int(255 * r), int(255 * g), int(255 * b)


def _box_px(detection: Detection, width: int, height: int) -> tuple[int, int, int, int]:
    return (
        int(round(detection.xmin * width)),
        int(round(detection.ymin * height)),
        int(round(detection.xmax * width)) - 1,
        int(round(detection.ymax * height)) - 1,
    )


def draw_detections(
    image: np.ndarray, detections: Sequence[Detection], captions: dict[int, str] | None = None
) -> np.ndarray:
    """A copy of ``image`` (RGB uint8) with the detections' boxes and captions drawn.

    ``captions`` maps a detection's index to its text; the default is ``label score``.
    """
    canvas = np.ascontiguousarray(image).copy()
    height, width = canvas.shape[:2]
    scale = max(0.35, height / 960.0)
    thickness = max(1, int(round(height / 240.0)))
    for index, detection in enumerate(detections):
        colour = _colour(int(detection.class_id))
        x0, y0, x1, y1 = _box_px(detection, width, height)
        cv2.rectangle(canvas, (x0, y0), (x1, y1), colour, thickness)
        text = (captions or {}).get(index, f"{detection.label} {detection.score:.2f}")
        baseline_y = max(y0 - 3, int(12 * scale / 0.35))
        cv2.putText(canvas, text, (x0, baseline_y), _FONT, scale, colour, 1, cv2.LINE_AA)
    return canvas


def _range_captions(
    matched: MatchedObjectArray | None, side: str, detections: Sequence[Detection]
) -> dict[int, str]:
    """Index of each matched detection on ``side`` -> ``label range`` text."""
    if matched is None:
        return {}
    captions = {}
    for obj in matched.objects:
        seen = obj.left if side == "left" else obj.right
        for index, detection in enumerate(detections):
            if detection == seen and index not in captions:
                value = obj.range_m
                what = f"{value:.1f} m" if math.isfinite(value) else "no range"
                captions[index] = f"{obj.label} {what}"
                break
    return captions


def render_debug_image(
    left: np.ndarray | None,
    right: np.ndarray | None,
    left_detections: DetectionArray | None,
    right_detections: DetectionArray | None,
    matched: MatchedObjectArray | None = None,
) -> np.ndarray:
    """``(H, W_left + W_right, 3)`` uint8 RGB: both annotated frames, left first.

    Each side takes its image (``(H, W, 3)`` uint8 RGB, or None when that camera is missing)
    and its ``DetectionArray``; ``matched`` is the pair's ``MatchedObjectArray``.
    The right panel is resized to the left's height when they differ.
    """
    if left is None and right is None:
        raise ValueError("render_debug_image needs at least one image")
    panels = []
    for side, image, array in (
        ("left", left, left_detections),
        ("right", right, right_detections),
    ):
        if image is None:
            panels.append(None)
            continue
        detections = array.detections if array is not None else ()
        panels.append(
            draw_detections(image, detections, _range_captions(matched, side, detections))
        )
    reference = panels[0] if panels[0] is not None else panels[1]
    filled = [np.zeros_like(reference) if p is None else p for p in panels]
    height = filled[0].shape[0]
    if filled[1].shape[0] != height:
        width = int(round(filled[1].shape[1] * height / filled[1].shape[0]))
        filled[1] = cv2.resize(filled[1], (width, height), interpolation=cv2.INTER_AREA)
    return np.hstack(filled)
