"""Shared pieces of the bag tests: a small rig, a ground-truth detector and two bag readers."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader

from dragline_perception.data.annotations import ImageDetections
from dragline_perception.data.stereo_scenes import CycleConfig, RigConfig, cycle_frames
from dragline_perception.detection.classes import CLASS_NAMES

SMALL_RIG = RigConfig(width=160, height=120)


def small_cycle(frames: int) -> CycleConfig:
    return CycleConfig(frames=frames)


def _key(image: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(image).tobytes()).hexdigest()


class TruthDetector:
    """Returns the visible true boxes of a generated image (looked up by its pixels)."""

    class_names = CLASS_NAMES

    def __init__(self, rig: RigConfig, cycle: CycleConfig, seed: int = 0) -> None:
        self.table: dict[str, ImageDetections] = {}
        for frame in cycle_frames(rig, cycle, seed):
            for side, image in (("left", frame.left_image), ("right", frame.right_image)):
                views = [(getattr(o, side), o.class_id) for o in frame.objects]
                boxes = [v.visible_box for v, _ in views if v is not None and v.visible_box]
                labels = [c for v, c in views if v is not None and v.visible_box]
                self.table[_key(image)] = ImageDetections(
                    np.array(boxes, dtype=np.float64).reshape(-1, 4),
                    np.full(len(boxes), 0.9),
                    labels,
                )
        self.calls = 0

    def detect(self, images: list[np.ndarray]) -> list[ImageDetections]:
        self.calls += 1
        empty = ImageDetections(np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64))
        return [self.table.get(_key(image), empty) for image in images]


def read_with_rosbags(folder: Path) -> list[tuple[str, int, Any]]:
    """Every message of a rosbag2 folder: ``(topic, log time ns, message)``."""
    with AnyReader([folder]) as reader:
        return [
            (connection.topic, stamp, reader.deserialize(raw, connection.msgtype))
            for connection, stamp, raw in reader.messages()
        ]


def read_with_mcap_ros2(file: Path) -> list[tuple[str, int, Any]]:
    """Every message of an MCAP file, decoded by mcap_ros2 from the embedded definitions."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from mcap_ros2.reader import read_ros2_messages

        return [(m.channel.topic, m.log_time_ns, m.ros_msg) for m in read_ros2_messages(file)]


def same(a: Any, b: Any) -> bool:
    """Deep equality of results (compared as records), with NaN equal to NaN."""
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return type(a) is type(b) and same(a.as_record(), b.as_record())
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b
