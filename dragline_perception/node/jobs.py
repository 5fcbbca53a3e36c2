"""The units of work the node's worker runs, and what one produces (ROS-free).

A :class:`PairJob` is one synchronised left/right pair with the tilts chosen for it; a
:class:`SingleJob` is one camera's frame while the other is silent. :func:`run_pair` and
:func:`run_single` call the shared :class:`~dragline_perception.pipeline.StereoPipeline` and
turn its result into the ``DetectionArray`` / ``MatchedObjectArray`` dataclasses of
:mod:`dragline_perception.results`, exactly as bag replay does from the same inputs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from dragline_perception.pipeline import StereoFrame, StereoPipeline
from dragline_perception.ranging.camera import PinholeIntrinsics
from dragline_perception.results import DetectionArray, MatchedObjectArray

__all__ = ["CameraFrame", "JobOutput", "PairJob", "SingleJob", "run_pair", "run_single"]

@dataclass(frozen=True)
class CameraFrame:
    """One decoded camera image.

    Attributes:
        camera: ``"left"`` or ``"right"``.
        stamp_ns: the image header stamp, integer nanoseconds.
        frame_id: the image header frame.
        rgb: ``(H, W, 3)`` uint8 RGB.
        intrinsics: from this camera's CameraInfo when known and of this image's size.
    """

    camera: str
    stamp_ns: int
    frame_id: str
    rgb: np.ndarray
    intrinsics: PinholeIntrinsics | None = None


@dataclass(frozen=True)
class PairJob:
    """A synchronised pair; tilts in radians (NaN: unknown), ``tilt_source`` per camera
    ``"topic"`` (a fresh reading) or ``"parameter"`` (the static fallback)."""

    left: CameraFrame
    right: CameraFrame
    left_tilt_rad: float
    right_tilt_rad: float
    tilt_source: dict[str, str] = field(default_factory=dict)

    def stereo_frame(self) -> StereoFrame:
        """The pipeline input; stamped with the left image (the pair's stamp). Intrinsics are
        passed only when both cameras have them (the pipeline uses them as a pair)."""
        both = self.left.intrinsics is not None and self.right.intrinsics is not None
        return StereoFrame(
            self.left.rgb,
            self.right.rgb,
            self.left_tilt_rad,
            self.right_tilt_rad,
            stamp_ns=self.left.stamp_ns,
            left_intrinsics=self.left.intrinsics if both else None,
            right_intrinsics=self.right.intrinsics if both else None,
        )


@dataclass(frozen=True)
class SingleJob:
    """One camera's frame, processed alone because the other camera is silent."""

    frame: CameraFrame


@dataclass
class JobOutput:
    """Results of one job: ``detections`` by camera, ``matched`` (None for a single frame),
    and the pipeline call's duration in seconds."""

    detections: dict[str, DetectionArray]
    matched: MatchedObjectArray | None
    seconds: float


def run_pair(pipeline: StereoPipeline, job: PairJob, rig_frame_id: str) -> JobOutput:
    """Detect both views in one batch, match, range; the result as msg/ dataclasses."""
    result = pipeline.process(job.stereo_frame())
    names = pipeline.class_names
    detections = {
        "left": DetectionArray.from_detections(
            result.left, result.left_size, "left", job.left.stamp_ns, job.left.frame_id, names
        ),
        "right": DetectionArray.from_detections(
            result.right, result.right_size, "right", job.right.stamp_ns, job.right.frame_id, names
        ),
    }
    matched = MatchedObjectArray.from_result(result, rig_frame_id, names)
    return JobOutput(detections, matched, result.seconds)


def run_single(pipeline: StereoPipeline, job: SingleJob) -> JobOutput:
    """Detections of one camera's frame; no match, no range."""
    start = time.perf_counter()
    frame = job.frame
    detections = pipeline.process_single(frame.rgb)
    size = (frame.rgb.shape[1], frame.rgb.shape[0])
    array = DetectionArray.from_detections(
        detections, size, frame.camera, frame.stamp_ns, frame.frame_id, pipeline.class_names
    )
    return JobOutput({frame.camera: array}, None, time.perf_counter() - start)
