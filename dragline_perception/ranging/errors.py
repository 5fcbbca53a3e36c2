"""The one exception of the ranging package.

Every check at an entry point of :mod:`dragline_perception.ranging` raises :class:`RangingError`
with a message that names the bad value, says why it is bad and, where there is one, what to
do. ``code`` is a short machine-readable tag (e.g. ``"parallel_rays"``) so a per-frame
pipeline can count rejections by kind without parsing messages.
"""

from __future__ import annotations

from dragline_perception.errors import PerceptionError

__all__ = ["RangingError"]


class RangingError(PerceptionError, ValueError):
    """A stereo-ranging input that cannot give a range (bad angle, baseline, box or camera).

    Attributes:
        code: short tag of the kind of failure, e.g. ``"non_finite_angle"``,
            ``"angle_out_of_range"``, ``"parallel_rays"``, ``"bad_baseline"``, ``"bad_sigma"``,
            ``"bad_intrinsics"``, ``"bad_boxes"``, ``"bad_parameter"``.
    """

    def __init__(self, message: str, code: str = "invalid_input") -> None:
        super().__init__(message)
        self.code = code
