"""The node's input side: camera, tilt and CameraInfo messages -> jobs for the worker.

:class:`StereoInputs` runs in the executor thread and never waits for the detector. For each
image it decodes the message (refusing bad ones, counted by reason), then either offers the
frame to the time synchroniser (both cameras alive: a completed pair becomes a
:class:`~.jobs.PairJob` with each camera's tilt) or, when the other camera has sent no usable
image for over ``camera_timeout_s``, makes it a :class:`~.jobs.SingleJob` on its own.

Tilt readings are ``geometry_msgs/Vector3Stamped`` with ``vector.x`` the tilt in radians (or,
with ``tilt_type = joint_state``, ``sensor_msgs/JointState`` with ``position[0]``); a pair
takes each camera's newest reading within ``tilt_max_age_s`` of that image's stamp, else the
``<side>_tilt_rad`` parameter. Times are integer nanoseconds (steady clock for arrivals).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, JointState

from dragline_perception.images import ImageError, decode_image
from dragline_perception.node.health import CameraInput, RateLimitedWarner
from dragline_perception.node.jobs import CameraFrame, PairJob, SingleJob
from dragline_perception.node.live_messages import time_to_ns
from dragline_perception.ranging.camera import PinholeIntrinsics
from dragline_perception.ranging.errors import RangingError
from dragline_perception.ranging.sync import ApproximateTimeSync, LatestValue, SyncedPair

__all__ = ["SIDES", "TILT_TYPES", "StereoInputs", "tilt_reading"]

SIDES = ("left", "right")
_NS_PER_S = 1_000_000_000


TILT_TYPES = {"vector3_stamped": Vector3Stamped, "joint_state": JointState}
"""``tilt_type`` parameter value -> message type of the tilt topics."""


def tilt_reading(msg: Vector3Stamped | JointState) -> float:
    """The tilt in radians: ``vector.x``, or a JointState's ``position[0]`` (NaN if empty)."""
    if isinstance(msg, JointState):
        return float(msg.position[0]) if len(msg.position) else float("nan")
    return float(msg.vector.x)


def _other(side: str) -> str:
    return "right" if side == "left" else "left"


class StereoInputs:
    """Decoding, pairing and tilt lookup for both cameras.

    Args:
        cameras: per side its :class:`CameraInput` (topic names, arrival counters).
        sync: pairs left and right frames by stamp.
        tilt_max_age_s: freshness of a tilt reading, seconds.
        compressed: images are ``sensor_msgs/CompressedImage`` (else ``Image``).
        warner: counts and logs refused input.
        submit: hands a job to the worker.
        parameter: reads a node parameter now (``camera_timeout_s``, ``<side>_tilt_rad``,
            ``<side>_tilt_topic``), so runtime changes apply at once.
    """

    def __init__(
        self,
        cameras: dict[str, CameraInput],
        sync: ApproximateTimeSync,
        tilt_max_age_s: float,
        compressed: bool,
        warner: RateLimitedWarner,
        submit: Callable[[PairJob | SingleJob], object],
        parameter: Callable[[str], Any],
    ) -> None:
        self.cameras = cameras
        self.sync = sync
        self.tilts = {side: LatestValue(tilt_max_age_s) for side in SIDES}
        self.intrinsics: dict[str, PinholeIntrinsics | None] = {side: None for side in SIDES}
        self._compressed = compressed
        self._warner = warner
        self._submit = submit
        self._parameter = parameter
        self._lock = threading.Lock()

    def set_slop(self, slop_s: float) -> None:
        """Change the synchroniser's slop, seconds."""
        with self._lock:
            self.sync.slop_ns = round(slop_s * _NS_PER_S)

    def set_tilt_max_age(self, max_age_s: float) -> None:
        """Change the tilt readings' freshness, seconds."""
        with self._lock:
            for tilt in self.tilts.values():
                tilt.max_age_ns = round(max_age_s * _NS_PER_S)

    def bad(self, side: str, reason: str, message: str) -> None:
        """Count one refused input of ``side`` and warn (rate-limited)."""
        self.cameras[side].bad_frames += 1
        self._warner.warn(reason, message)

    def on_image(self, side: str, msg: Image | CompressedImage, now_ns: int, active: bool) -> None:
        """One camera message; while not ``active`` only its arrival is counted."""
        camera = self.cameras[side]
        if not active:
            camera.record_frame(now_ns)
            return
        try:
            rgb = decode_image(msg, compressed=self._compressed)
        except ImageError as err:
            self.bad(side, err.reason, f"{side} image on {camera.topic}: {err}")
            return
        camera.record_frame(now_ns)  # a usable image: the camera is alive
        stamp_ns = time_to_ns(msg.header.stamp)
        intrinsics = self._intrinsics_for(side, rgb)
        frame = CameraFrame(side, stamp_ns, msg.header.frame_id, rgb, intrinsics)
        self._offer(frame, now_ns)

    def _intrinsics_for(self, side: str, rgb) -> PinholeIntrinsics | None:
        k = self.intrinsics[side]
        if k is None or (k.width, k.height) == (rgb.shape[1], rgb.shape[0]):
            return k
        self.bad(
            side,
            "camera_info_size_mismatch",
            f"{side} CameraInfo is for {k.width}x{k.height} but the image is "
            f"{rgb.shape[1]}x{rgb.shape[0]}; ranging it without intrinsics",
        )
        return None

    def _offer(self, frame: CameraFrame, now_ns: int) -> None:
        side = frame.camera
        timeout_s = self._parameter("camera_timeout_s")
        with self._lock:
            if self.cameras[_other(side)].silent_s(now_ns) > timeout_s:
                job: PairJob | SingleJob | None = SingleJob(frame)
            else:
                add = self.sync.add_left if side == "left" else self.sync.add_right
                job = self._pair_job(add(frame.stamp_ns, frame))
        if job is not None:
            self._submit(job)

    def _pair_job(self, pair: SyncedPair | None) -> PairJob | None:
        if pair is None:
            return None
        tilts, sources = {}, {}
        for side, frame in (("left", pair.left), ("right", pair.right)):
            reading = self.tilts[side].get(frame.stamp_ns)
            sources[side] = "parameter" if reading is None else "topic"
            tilts[side] = self._parameter(f"{side}_tilt_rad") if reading is None else reading
        return PairJob(pair.left, pair.right, tilts["left"], tilts["right"], sources)

    def on_tilt(self, side: str, msg: Vector3Stamped | JointState) -> None:
        """One tilt reading; a non-finite (or missing) angle is refused."""
        value = tilt_reading(msg)
        if not math.isfinite(value):
            topic = self._parameter(f"{side}_tilt_topic")
            self.bad(side, "nan_tilt", f"{side} tilt on {topic} is {value!r}")
            return
        with self._lock:
            self.tilts[side].update(time_to_ns(msg.header.stamp), value)

    def on_camera_info(self, side: str, msg: CameraInfo) -> None:
        """One CameraInfo; an uncalibrated or malformed one is refused."""
        try:
            k = PinholeIntrinsics.from_camera_info_k(msg.k, msg.width, msg.height)
        except RangingError as err:
            self.bad(side, "bad_camera_info", f"{side} CameraInfo: {err}")
            return
        self.intrinsics[side] = k

    def mode(self, now_ns: int) -> str:
        """``stereo``, ``left only``, ``right only`` or ``no input`` (by ``camera_timeout_s``)."""
        timeout_s = self._parameter("camera_timeout_s")
        silent = {side: self.cameras[side].silent_s(now_ns) > timeout_s for side in SIDES}
        if all(silent.values()):
            return "no input"
        if silent["right"]:
            return "left only"
        if silent["left"]:
            return "right only"
        return "stereo"
