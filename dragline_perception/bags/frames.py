"""A stereo bag's messages as the pipeline's frames: pair the views, attach tilts and intrinsics.

Per camera the bag holds images (``sensor_msgs/Image`` on the image topic, or
``sensor_msgs/CompressedImage`` on ``<image topic>/compressed``; the first kind seen for a camera
is used, the other ignored), optional ``sensor_msgs/CameraInfo`` and tilt readings
(``geometry_msgs/Vector3Stamped`` ``vector.x`` or ``sensor_msgs/JointState`` ``position[0]``,
radians; ``docs/sample_bag.md``). The live node's rules apply:

* left and right images are paired by their header stamps with
  :class:`~dragline_perception.ranging.sync.ApproximateTimeSync` (``slop_s``);
* each camera's tilt is the latest reading (by its header stamp) within ``tilt_max_age_s`` of
  the image's stamp (:class:`~dragline_perception.ranging.sync.LatestValue`), so a reading
  must come before its image in the bag, as it does live;
* intrinsics come from each camera's latest CameraInfo when both are valid and match their
  image's size; otherwise the pair is ranged from the tilts alone (counted in ``notes``).

A pair that cannot be used is skipped and counted in ``dropped`` by reason: an image that does
not decode (``unknown_encoding``, ``size_mismatch``, ``undecodable_image``), a tilt reading that
is missing (``no_tilt``) or not finite (``nan_tilt``). Images that never pair are counted as
``unpaired_left`` / ``unpaired_right``. Stamps are integer nanoseconds.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from dragline_perception.bags.convert import (
    camera_info_intrinsics,
    message_to_rgb,
    stamp_ns,
    tilt_from_message,
)
from dragline_perception.bags.errors import FrameError
from dragline_perception.bags.reading import BagMessage, BagReader
from dragline_perception.pipeline import StereoFrame
from dragline_perception.ranging.camera import PinholeIntrinsics
from dragline_perception.ranging.sync import ApproximateTimeSync, LatestValue

__all__ = ["BagTopics", "FramePair", "PairSettings", "StereoPairs"]

SIDES = ("left", "right")
_IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")


@dataclass(frozen=True)
class BagTopics:
    """Input topic names; a camera's compressed images are on ``<image topic>/compressed``."""

    left_image: str = "/camera/left/image_raw"
    right_image: str = "/camera/right/image_raw"
    left_camera_info: str = "/camera/left/camera_info"
    right_camera_info: str = "/camera/right/camera_info"
    left_tilt: str = "/camera/left/tilt"
    right_tilt: str = "/camera/right/tilt"

    def image(self, side: str) -> str:
        return self.left_image if side == "left" else self.right_image

    def camera_info(self, side: str) -> str:
        return self.left_camera_info if side == "left" else self.right_camera_info

    def tilt(self, side: str) -> str:
        return self.left_tilt if side == "left" else self.right_tilt

    def all(self) -> tuple[str, ...]:
        """Every topic read: raw and compressed images, camera infos, tilts."""
        return tuple(
            topic
            for side in SIDES
            for topic in (
                self.image(side),
                self.image(side) + "/compressed",
                self.camera_info(side),
                self.tilt(side),
            )
        )


@dataclass(frozen=True)
class PairSettings:
    """Pairing rules. Times in seconds.

    Attributes:
        slop_s: largest stamp difference of a left/right pair.
        queue_size: unpaired images kept per camera.
        tilt_max_age_s: a tilt reading older (or newer) than this is stale.
        use_camera_info: take intrinsics from CameraInfo (else range from tilts alone).
    """

    slop_s: float = 0.02
    queue_size: int = 10
    tilt_max_age_s: float = 0.25
    use_camera_info: bool = True


@dataclass(frozen=True)
class FramePair:
    """A usable pair: the pipeline frame (its stamp is the left image's) and both headers."""

    frame: StereoFrame
    right_stamp_ns: int
    left_frame_id: str
    right_frame_id: str


class StereoPairs:
    """Iterate a bag's usable stereo pairs; see the module docstring for the rules.

    ``dropped`` (reason -> pairs or images skipped) and ``notes`` (reason -> pairs ranged
    without intrinsics) fill in as it runs; the unpaired counts are added when the bag ends or
    breaks. Reading a damaged bag raises :class:`BagError` after the pairs before the damage.
    """

    def __init__(
        self,
        reader: BagReader,
        topics: BagTopics | None = None,
        settings: PairSettings | None = None,
    ) -> None:
        self.reader = reader
        self.topics = topics or BagTopics()
        self.settings = settings or PairSettings()
        self.dropped: Counter[str] = Counter()
        self.notes: Counter[str] = Counter()
        self._sync: ApproximateTimeSync[BagMessage, BagMessage] = ApproximateTimeSync(
            self.settings.slop_s, self.settings.queue_size
        )
        self._tilts = {side: LatestValue(self.settings.tilt_max_age_s) for side in SIDES}
        self._infos: dict[str, PinholeIntrinsics | str | None] = {side: None for side in SIDES}
        self._image_topic: dict[str, str | None] = {side: None for side in SIDES}
        self._route: dict[str, tuple[str, str]] = {}
        for side in SIDES:
            self._route[self.topics.image(side)] = ("image", side)
            self._route[self.topics.image(side) + "/compressed"] = ("image", side)
            self._route[self.topics.camera_info(side)] = ("info", side)
            self._route[self.topics.tilt(side)] = ("tilt", side)

    def expected_pairs(self) -> int | None:
        """Fewer of the two cameras' image counts, from the bag's index (None if unknown)."""
        counts = self.reader.counts
        if counts is None:
            return None
        per_side = []
        for side in SIDES:
            raw, compressed = self.topics.image(side), self.topics.image(side) + "/compressed"
            per_side.append(max(counts.get(raw, 0), counts.get(compressed, 0)))
        return min(per_side)

    def __iter__(self) -> Iterator[FramePair]:
        try:
            for message in self.reader.messages(self.topics.all()):
                pair = self._offer(message)
                if pair is not None:
                    yield pair
        finally:
            self.dropped["unpaired_left"] += self._sync.dropped_left + self._sync.pending_left
            self.dropped["unpaired_right"] += self._sync.dropped_right + self._sync.pending_right
            self.dropped = +self.dropped  # drop zero counts

    def _offer(self, message: BagMessage) -> FramePair | None:
        kind, side = self._route[message.topic]
        if kind == "tilt":
            try:
                value = tilt_from_message(message.message, message.msgtype)
            except FrameError:
                value = math.nan
            self._tilts[side].update(self._stamp(message), value)
            return None
        if kind == "info":
            try:
                self._infos[side] = camera_info_intrinsics(message.message)
            except FrameError as err:
                self._infos[side] = err.code
            return None
        if message.msgtype not in _IMAGE_TYPES:
            return None
        if self._image_topic[side] is None:
            self._image_topic[side] = message.topic
        if message.topic != self._image_topic[side]:
            return None
        stamp = self._stamp(message)
        add = self._sync.add_left if side == "left" else self._sync.add_right
        synced = add(stamp, message)
        if synced is None:
            return None
        try:
            return self._frame(
                synced.left_stamp_ns, synced.left, synced.right_stamp_ns, synced.right
            )
        except FrameError as err:
            self.dropped[err.code] += 1
            return None

    @staticmethod
    def _stamp(message: BagMessage) -> int:
        stamp = stamp_ns(message.message.header.stamp)
        return stamp if stamp else message.log_time_ns

    def _tilt(self, side: str, stamp: int) -> float:
        value = self._tilts[side].get(stamp)
        if value is None:
            raise FrameError(f"no {side} tilt reading within the max age at {stamp} ns", "no_tilt")
        if not math.isfinite(value):
            raise FrameError(f"{side} tilt reading at {stamp} ns is not finite", "nan_tilt")
        return value

    def _intrinsics(
        self, images: tuple[np.ndarray, np.ndarray]
    ) -> tuple[PinholeIntrinsics | None, PinholeIntrinsics | None]:
        if not self.settings.use_camera_info:
            return None, None
        found = []
        for side, image in zip(SIDES, images, strict=True):
            info = self._infos[side]
            if info is None:
                self.notes["no_camera_info"] += 1
                return None, None
            if isinstance(info, str):
                self.notes[info] += 1
                return None, None
            if (info.width, info.height) != (image.shape[1], image.shape[0]):
                self.notes["camera_info_size_mismatch"] += 1
                return None, None
            found.append(info)
        return found[0], found[1]

    def _frame(
        self, left_stamp: int, left: BagMessage, right_stamp: int, right: BagMessage
    ) -> FramePair:
        left_image = message_to_rgb(left.message, left.msgtype)
        right_image = message_to_rgb(right.message, right.msgtype)
        left_tilt, right_tilt = self._tilt("left", left_stamp), self._tilt("right", right_stamp)
        left_k, right_k = self._intrinsics((left_image, right_image))
        frame = StereoFrame(
            left_image, right_image, left_tilt, right_tilt, left_stamp, left_k, right_k
        )
        return FramePair(
            frame,
            right_stamp,
            str(left.message.header.frame_id),
            str(right.message.header.frame_id),
        )
