"""Stereo ranging (thesis 4.4.6): triangulation, view matching, frame pairing. No ROS, no torch.

Layers, one way: :mod:`.errors` <- :mod:`.triangulation` (eq. 4.18, angles -> range) and
:mod:`.camera` (intrinsics and tilts -> ray angles) <- :mod:`.matching` (left/right boxes ->
pairs, eq. 4.19); :mod:`.sync` (stamped streams -> frame pairs) stands alone.
"""

from dragline_perception.ranging.camera import (
    PinholeIntrinsics,
    StereoGeometry,
    left_ray_angle,
    right_ray_angle,
)
from dragline_perception.ranging.errors import RangingError
from dragline_perception.ranging.matching import (
    EpipolarSegment,
    Match,
    epipolar_segment,
    iou_matrix,
    match_by_iou,
    match_epipolar,
)
from dragline_perception.ranging.sync import ApproximateTimeSync, LatestValue, SyncedPair
from dragline_perception.ranging.triangulation import (
    AngleCase,
    RangeResult,
    triangulate,
    try_triangulate,
)

__all__ = [
    "AngleCase",
    "ApproximateTimeSync",
    "EpipolarSegment",
    "LatestValue",
    "Match",
    "PinholeIntrinsics",
    "RangeResult",
    "RangingError",
    "StereoGeometry",
    "SyncedPair",
    "epipolar_segment",
    "iou_matrix",
    "left_ray_angle",
    "match_by_iou",
    "match_epipolar",
    "right_ray_angle",
    "triangulate",
    "try_triangulate",
]
