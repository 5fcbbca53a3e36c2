"""The bucket-pose video protocol of thesis 4.6.2 (Table 4.5): detection rate per phase.

A dragline loading cycle is filmed and run through DragNet; frames are then sampled at 0.2
frames per second and the detection rate is reported for each operating phase: pre-load
swing, loading, hoisting, post-load swing, dumping. Objects and detections are scored with
the rule of Figure 4.16 (:func:`~dragline_perception.evaluation.confusion.confusion_matrix`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dragline_perception.data.annotations import ImageAnnotation, ImageDetections
from dragline_perception.detection.classes import CLASS_NAMES
from dragline_perception.evaluation._common import plain, ratio
from dragline_perception.evaluation.confusion import confusion_matrix
from dragline_perception.evaluation.errors import EvaluationError

__all__ = [
    "PHASES",
    "PhaseDetectionResult",
    "PhaseStats",
    "VideoFrame",
    "detection_rate_by_phase",
    "sample_frames",
]

PHASES: tuple[str, ...] = ("pre-load swing", "loading", "hoisting", "post-load swing", "dumping")
"""The five operating phases of one dragline cycle, in cycle order (thesis 4.6.2)."""

_TIME_TOLERANCE_S = 1e-9


@dataclass(frozen=True)
class VideoFrame:
    """One frame of a scored video.

    Attributes:
        time_s: frame time in seconds from any fixed origin.
        phase: one of :data:`PHASES`.
        ground_truth: the frame's labelled objects.
        detections: what the detector found in it.
    """

    time_s: float
    phase: str
    ground_truth: ImageAnnotation
    detections: ImageDetections

    def __post_init__(self) -> None:
        if self.phase not in PHASES:
            raise EvaluationError(
                f"frame at {self.time_s} s: unknown phase {self.phase!r}; use one of {PHASES}"
            )
        if not math.isfinite(self.time_s):
            raise EvaluationError(f"frame time {self.time_s} s is not finite")


def sample_frames(
    times_s: Sequence[float] | np.ndarray,
    sample_rate_hz: float = 0.2,
    start_s: float | None = None,
) -> np.ndarray:
    """Indices of the frames a ``sample_rate_hz`` sampling keeps, in time order.

    Ticks fall at ``start_s + k / sample_rate_hz`` (``k = 0, 1, ...``, up to the last frame
    time); each tick takes the first frame at or after it (1 ns tolerance). A frame taken by
    several ticks (a gap in the video) is kept once.

    Args:
        times_s: ``(F,)`` frame times in seconds, any order.
        sample_rate_hz: samples per second; the thesis uses 0.2 (one frame every 5 s).
        start_s: the first tick; default the earliest frame time.

    Returns:
        ``(S,)`` int64 indices into ``times_s``, by increasing time.
    """
    if not sample_rate_hz > 0:
        raise EvaluationError(f"sample_rate_hz must be > 0, got {sample_rate_hz}")
    times = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(times)):
        raise EvaluationError("frame times must be finite")
    if times.size == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(times, kind="stable")
    ordered = times[order]
    start = float(ordered[0]) if start_s is None else float(start_s)
    period = 1.0 / sample_rate_hz
    span = ordered[-1] - start
    if span < -_TIME_TOLERANCE_S:
        return np.zeros(0, dtype=np.int64)
    ticks = start + period * np.arange(math.floor(span / period + 1e-9) + 1)
    positions = np.searchsorted(ordered, ticks - _TIME_TOLERANCE_S, side="left")
    positions = np.unique(positions[positions < ordered.size])
    return order[positions].astype(np.int64)


@dataclass(frozen=True)
class PhaseStats:
    """Counts for one operating phase over the sampled frames.

    Attributes:
        phase: one of :data:`PHASES`.
        frames: sampled frames in the phase.
        objects: ground-truth objects in them (of the chosen class, if any).
        detected: those assigned a detection of any class (not Undetected).
        correct: those assigned a detection of their own class.
    """

    phase: str
    frames: int
    objects: int
    detected: int
    correct: int

    @property
    def detection_rate(self) -> float:
        """detected / objects; ``nan`` if the phase has no objects."""
        return float(ratio(self.detected, self.objects))

    @property
    def accuracy(self) -> float:
        """correct / objects; ``nan`` if the phase has no objects."""
        return float(ratio(self.correct, self.objects))

    def as_dict(self) -> dict:
        return {
            "phase": self.phase,
            "frames": self.frames,
            "objects": self.objects,
            "detected": self.detected,
            "correct": self.correct,
            "detection_rate": plain(self.detection_rate),
            "accuracy": plain(self.accuracy),
        }


@dataclass(frozen=True)
class PhaseDetectionResult:
    """Table 4.5's outcome: per-phase detection counts on the sampled frames.

    Attributes:
        phases: one :class:`PhaseStats` per entry of :data:`PHASES`, in that order.
        sampled_indices: ``(S,)`` int64 indices of the sampled frames in the input.
        class_name: the class scored, or ``None`` for all classes.
        sample_rate_hz, iou_threshold, score_threshold: the settings used.
    """

    phases: tuple[PhaseStats, ...]
    sampled_indices: np.ndarray
    class_name: str | None
    sample_rate_hz: float
    iou_threshold: float
    score_threshold: float

    def phase(self, name: str) -> PhaseStats:
        """The stats of phase ``name``."""
        for stats in self.phases:
            if stats.phase == name:
                return stats
        raise EvaluationError(f"unknown phase {name!r}; use one of {PHASES}")

    @property
    def overall(self) -> PhaseStats:
        """All phases together (``phase="all"``)."""
        return PhaseStats(
            "all",
            sum(s.frames for s in self.phases),
            sum(s.objects for s in self.phases),
            sum(s.detected for s in self.phases),
            sum(s.correct for s in self.phases),
        )

    def as_dict(self) -> dict:
        return {
            "class_name": self.class_name,
            "sample_rate_hz": float(self.sample_rate_hz),
            "iou_threshold": float(self.iou_threshold),
            "score_threshold": float(self.score_threshold),
            "sampled_indices": [int(i) for i in self.sampled_indices],
            "phases": [stats.as_dict() for stats in self.phases],
            "overall": self.overall.as_dict(),
        }


def detection_rate_by_phase(
    frames: Sequence[VideoFrame],
    sample_rate_hz: float = 0.2,
    class_name: str | None = None,
    iou_threshold: float = 0.5,
    score_threshold: float = 0.5,
    start_s: float | None = None,
    class_names: Sequence[str] = CLASS_NAMES,
) -> PhaseDetectionResult:
    """Detection rate per operating phase on frames sampled at ``sample_rate_hz`` (4.6.2).

    Frames are sampled with :func:`sample_frames`; in each sampled frame, objects and
    detections are assigned by the Figure 4.16 rule (:func:`confusion_matrix`: score ``>=
    score_threshold``, IoU ``>= iou_threshold``, any class, one-to-one, greedy by score). An
    object is *detected* if it got a detection of any class, *correct* if of its own class.

    Args:
        frames: the video's frames, any order.
        sample_rate_hz: the thesis's 0.2 frames per second by default.
        class_name: score only objects of this class (e.g. ``"Dragline Bucket"``); detections
            of every class still compete for them.
        iou_threshold, score_threshold: as for :func:`confusion_matrix`.
        start_s: first sampling tick; default the earliest frame.
        class_names: the label map.
    """
    class_names = tuple(class_names)
    for frame in frames:
        if not isinstance(frame, VideoFrame):
            raise EvaluationError(f"frames must be VideoFrame records, got {type(frame).__name__}")
    if class_name is None:
        rows = np.arange(len(class_names))
    elif class_name in class_names:
        rows = np.array([class_names.index(class_name)])
    else:
        raise EvaluationError(f"unknown class {class_name!r}; the label map has {class_names}")
    sampled = sample_frames([frame.time_s for frame in frames], sample_rate_hz, start_s)
    stats = []
    for phase in PHASES:
        chosen = [frames[i] for i in sampled if frames[i].phase == phase]
        result = confusion_matrix(
            [frame.ground_truth for frame in chosen],
            [frame.detections for frame in chosen],
            iou_threshold=iou_threshold,
            score_threshold=score_threshold,
            class_names=class_names,
        )
        matrix = result.matrix[rows]
        stats.append(
            PhaseStats(
                phase=phase,
                frames=len(chosen),
                objects=int(matrix.sum()),
                detected=int(matrix[:, :-1].sum()),
                correct=int(matrix[np.arange(len(rows)), rows].sum()),
            )
        )
    return PhaseDetectionResult(
        tuple(stats), sampled, class_name, sample_rate_hz, iou_threshold, score_threshold
    )
