"""Prescribed bucket kinematics: placement on the bed, then a straight drag (thesis 3.3.3).

The bucket frame (``geometry``) has its origin at the lip's cutting edge, x forward along the
drag. In the world, the bin starts at x = 0 and the bucket is dragged along +x. A drag is:

1. placement: the bucket, pitched nose-down by ``pitch_deg`` (rotation about +y), is lowered
   from ``clearance_m`` above the bed surface until its lowest point (the teeth tips, or the
   lip's cutting edge) is ``engagement_depth_m`` below it, in ``placement_time_s``;
2. drag: it moves along +x at ``speed_m_per_s`` for ``drag_lengths`` bucket lengths at that
   depth (the thesis reports payload after four bucket lengths).

The bucket is kinematic (the thesis's PFC model moves it at a set velocity): the contact force
on it is the resistance a drag rope would have to overcome.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from dragline_sim.dem.boundaries import RigidMotion
from dragline_sim.dem.geometry import rotation_matrix
from dragline_sim.errors import ConfigError


@dataclass(frozen=True)
class DragSpec:
    """How the bucket is placed and dragged (SI; typical BE 1370 drag speeds 1.5-2.0 m/s)."""

    speed_m_per_s: float = 1.75
    engagement_depth_m: float = 0.5
    pitch_deg: float = 10.0
    drag_lengths: float = 4.0
    placement_time_s: float = 1.0
    clearance_m: float = 0.2
    start_in_bucket_lengths: float = 1.5  # lip's start x, in bucket lengths from the rear wall

    def __post_init__(self) -> None:
        checks = {
            "speed_m_per_s": self.speed_m_per_s > 0,
            "engagement_depth_m": self.engagement_depth_m >= 0,
            "pitch_deg": -45.0 < self.pitch_deg < 45.0,
            "drag_lengths": self.drag_lengths > 0,
            "placement_time_s": self.placement_time_s > 0,
            "clearance_m": self.clearance_m >= 0,
            "start_in_bucket_lengths": self.start_in_bucket_lengths >= 1.0,
        }
        for name, ok in checks.items():
            if not ok:
                raise ConfigError(f"drag {name} = {getattr(self, name)} is out of range")

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class DragPath:
    """The world-frame path of the lip: built by :func:`drag_path`."""

    spec: DragSpec
    start_x_m: float
    surface_z_m: float
    drag_distance_m: float
    lowest_point_z_m: float = 0.0  # lowest bucket point below the lip origin, pitched (<= 0)

    @property
    def pitch_rad(self) -> float:
        return math.radians(self.spec.pitch_deg)

    @property
    def drag_start_s(self) -> float:
        return self.spec.placement_time_s

    @property
    def end_time_s(self) -> float:
        return self.spec.placement_time_s + self.drag_distance_m / self.spec.speed_m_per_s

    @property
    def rotation(self) -> np.ndarray:
        """Bucket frame -> world rotation (3, 3), constant over the drag."""
        return rotation_matrix(np.array([0.0, self.pitch_rad, 0.0]))

    def motion(self) -> RigidMotion:
        """Waypoints: start above the surface, placed, end of the drag (lip positions)."""
        s = self.spec
        z_start = self.surface_z_m + s.clearance_m - self.lowest_point_z_m
        z_dig = self.surface_z_m - s.engagement_depth_m - self.lowest_point_z_m
        x0 = self.start_x_m
        rotvec = [0.0, self.pitch_rad, 0.0]
        return RigidMotion(
            times=np.array([0.0, self.drag_start_s, self.end_time_s]),
            positions=np.array(
                [[x0, 0.0, z_start], [x0, 0.0, z_dig], [x0 + self.drag_distance_m, 0.0, z_dig]]
            ),
            rotations=np.array([rotvec, rotvec, rotvec]),
        )

    def lip_position(self, t: float) -> np.ndarray:
        """World position (3,) of the lip's cutting edge at time t (s)."""
        _, translation, _, _ = self.motion().state(t)
        return np.asarray(translation, dtype=float)

    def drag_distance(self, t: float) -> float:
        """Horizontal distance dragged by time t (m): 0 during placement."""
        return float(
            np.clip((t - self.drag_start_s) * self.spec.speed_m_per_s, 0.0, self.drag_distance_m)
        )

    def velocity(self, t: float) -> np.ndarray:
        _, _, velocity, _ = self.motion().state(t)
        return np.asarray(velocity, dtype=float)


def drag_path(
    spec: DragSpec,
    bucket_length_m: float,
    bin_lo,
    bin_hi,
    surface_z_m: float,
    bucket_vertices: np.ndarray | None = None,
):
    """The path for a bucket of ``bucket_length_m`` in the bin [bin_lo, bin_hi]; checks that the
    whole drag stays inside the bin with a bucket length of margin ahead of the lip.
    ``bucket_vertices`` (V, 3), bucket frame: the engagement depth and clearance are measured
    from their lowest point once pitched (default: from the lip origin)."""
    start = float(bin_lo[0]) + spec.start_in_bucket_lengths * bucket_length_m
    distance = spec.drag_lengths * bucket_length_m
    end = start + distance
    if end + bucket_length_m > float(bin_hi[0]):
        raise ConfigError(
            f"the drag ends {end:.1f} m along a bin {bin_hi[0] - bin_lo[0]:.1f} m long, less "
            "than a bucket length from its front wall; lengthen the bin "
            "(length_in_bucket_lengths) or shorten the drag (drag_lengths)"
        )
    lowest = 0.0
    if bucket_vertices is not None and len(bucket_vertices):
        rotation = rotation_matrix(np.array([0.0, math.radians(spec.pitch_deg), 0.0]))
        lowest = float(min(0.0, (np.asarray(bucket_vertices) @ rotation.T)[:, 2].min()))
    return DragPath(spec, start, float(surface_z_m), distance, lowest)
