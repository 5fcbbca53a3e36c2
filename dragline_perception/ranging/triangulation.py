r"""Two-camera triangulation of the thesis's distance measurement model (section 4.4.6, eq. 4.18).

Geometry (a plane containing the baseline and both cameras' rays; lengths in metres, angles in
radians):

* the baseline is the X axis, its mid-point the origin; camera 1 (left) sits at ``(-x/2, 0)``,
  camera 2 (right) at ``(+x/2, 0)``; ``x > 0`` is the baseline length;
* the object is at ``(X, H)`` with ``H > 0`` (in front of the baseline). ``H`` is the
  perpendicular distance from the object to the baseline line, ``X`` its offset along the
  baseline from the mid-point (positive toward camera 2), and ``S = sqrt(X^2 + H^2)`` its
  distance from the mid-point (thesis "S");
* ``theta1`` is the interior angle at camera 1 between the baseline direction toward camera 2
  and the ray to the object, ``theta2`` the interior angle at camera 2 between the baseline
  direction toward camera 1 and its ray; both lie in ``(0, pi)``, and the rays meet in front of
  the baseline only if ``theta1 + theta2 < pi`` (the angle at the object, the *convergence
  angle*, is ``pi - theta1 - theta2``).

Hence ``tan(theta1) = H / (X + x/2)`` and ``tan(theta2) = H / (x/2 - X)``.

Derivation of the three cases of eq. 4.18 (the printed case labels are garbled; the formulas
are the ones below):

1. Both angles acute (``theta1, theta2 < pi/2``; the object's foot lies between the cameras,
   ``-x/2 < X < x/2``). The foot splits the baseline into ``d1 = H / tan(theta1)`` and
   ``d2 = H / tan(theta2)`` with ``d1 + d2 = x``, so
   ``H = x tan(theta1) tan(theta2) / (tan(theta1) + tan(theta2))`` and
   ``X = d1 - x/2 = x tan(theta2) / (tan(theta1) + tan(theta2)) - x/2``. The thesis prints
   ``0.5x - x tan(theta2) / (tan(theta1) + tan(theta2))``, which is ``-X``; it is squared in S.
2. ``theta1`` obtuse (the foot lies beyond camera 1, ``X < -x/2``). With
   ``a = pi - theta1`` (acute) and ``d = -X - x/2 > 0``: ``H = d tan(a) = (x + d) tan(theta2)``,
   so ``d = x tan(theta2) / (tan(pi - theta1) - tan(theta2))``, ``X = -(x/2 + d)`` and
   ``H = d tan(pi - theta1)``. ``tan(pi - theta1) > tan(theta2)`` is exactly
   ``theta1 + theta2 < pi``. This is the thesis's first case, with ``|X| = 0.5x + d``.
3. ``theta2`` obtuse (the foot lies beyond camera 2, ``X > x/2``), the mirror image: with
   ``d = X - x/2 = x tan(theta1) / (tan(pi - theta2) - tan(theta1))``, ``X = x/2 + d`` and
   ``H = d tan(pi - theta2)``. This is the thesis's third case (printed with the second case's
   label).

The boundary where one angle is exactly ``pi/2`` puts the object straight in front of that
camera: ``theta1 = pi/2`` gives ``X = -x/2, H = x tan(theta2)``; ``theta2 = pi/2`` gives
``X = x/2, H = x tan(theta1)`` (both ``pi/2`` is the parallel-ray case, rejected).

All cases are one formula by the law of sines in the triangle (camera 1, camera 2, object),
whose angle at the object is ``pi - theta1 - theta2``: the side from camera 1 to the object is
``r1 = x sin(theta2) / sin(theta1 + theta2)``, so

    ``H = r1 sin(theta1) = x sin(theta1) sin(theta2) / sin(theta1 + theta2)``
    ``X = r1 cos(theta1) - x/2 = (x/2) sin(theta2 - theta1) / sin(theta1 + theta2)``.

:func:`solve_thesis_cases` evaluates the case form, :func:`solve_law_of_sines` the unified form;
:func:`triangulate` uses the unified form (no branches, smooth across the case boundaries).

Uncertainty (first order, independent inputs): with ``D = sin(theta1 + theta2)``,
``dH/dtheta1 = x sin^2(theta2) / D^2``, ``dH/dtheta2 = x sin^2(theta1) / D^2``,
``dX/dtheta1 = -x sin(theta2) cos(theta2) / D^2``, ``dX/dtheta2 = x sin(theta1) cos(theta1) / D^2``,
``dQ/dx = Q / x`` for ``Q`` in ``(X, H, S)``, and ``dS = (X dX + H dH) / S``.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from dragline_perception.ranging.errors import RangingError

__all__ = [
    "DEFAULT_MIN_CONVERGENCE_RAD",
    "RIGHT_ANGLE_TOLERANCE_RAD",
    "AngleCase",
    "RangeResult",
    "classify_angles",
    "range_jacobian",
    "solve_law_of_sines",
    "solve_thesis_cases",
    "triangulate",
    "try_triangulate",
    "validate_angles",
]

DEFAULT_MIN_CONVERGENCE_RAD = 1e-3
"""Smallest accepted angle at the object, ``pi - theta1 - theta2`` (radians). At 1 mrad the
object is about 1000 baselines away, where a 1 mrad tilt error already doubles the range."""

RIGHT_ANGLE_TOLERANCE_RAD = 1e-12
"""An angle within this of ``pi/2`` takes the right-angle boundary formula of eq. 4.18."""


class AngleCase(enum.Enum):
    """Which case of eq. 4.18 a pair of angles falls in (where the object's foot lies)."""

    BOTH_ACUTE = "both_acute"  # between the cameras' perpendiculars
    LEFT_OBTUSE = "left_obtuse"  # theta1 > pi/2: beyond camera 1
    RIGHT_OBTUSE = "right_obtuse"  # theta2 > pi/2: beyond camera 2
    LEFT_RIGHT_ANGLE = "left_right_angle"  # theta1 = pi/2: straight in front of camera 1
    RIGHT_RIGHT_ANGLE = "right_right_angle"  # theta2 = pi/2: straight in front of camera 2


@dataclass(frozen=True)
class RangeResult:
    """One triangulated object (lengths in metres, angles in radians).

    Attributes:
        range_m: S, distance from the baseline mid-point (eq. 4.18); NaN when not valid.
        perpendicular_distance_m: H, distance from the object to the baseline line.
        offset_m: X, offset of the object's foot along the baseline from the mid-point,
            positive toward camera 2 (right).
        range_sigma_m: one standard deviation of S from the angle (and baseline) sigmas.
        perpendicular_sigma_m: one standard deviation of H.
        theta1_rad, theta2_rad: the input angles.
        valid: False when the angles or baseline could not give a range.
        reason: why not (the :class:`RangingError` message); ``""`` when valid.
        code: the :attr:`RangingError.code` of the failure; ``""`` when valid.
    """

    range_m: float
    perpendicular_distance_m: float
    offset_m: float
    range_sigma_m: float
    perpendicular_sigma_m: float
    theta1_rad: float
    theta2_rad: float
    valid: bool = True
    reason: str = ""
    code: str = ""


def validate_angles(
    theta1_rad: float,
    theta2_rad: float,
    baseline_m: float,
    min_convergence_rad: float = DEFAULT_MIN_CONVERGENCE_RAD,
) -> None:
    """Raise :class:`RangingError` unless the angles and baseline give a range in front.

    Checks, in order: a finite positive baseline; finite angles; each angle in ``(0, pi)``;
    rays converging with ``theta1 + theta2 < pi - min_convergence_rad``.
    """
    if not math.isfinite(min_convergence_rad) or not 0.0 <= min_convergence_rad < math.pi:
        raise RangingError(
            f"min_convergence_rad={min_convergence_rad!r} must be finite and in [0, pi)",
            "bad_parameter",
        )
    if not math.isfinite(baseline_m) or baseline_m <= 0.0:
        raise RangingError(
            f"baseline {baseline_m!r} m must be finite and positive: it is the distance between "
            "the two cameras",
            "bad_baseline",
        )
    for name, angle in (("theta1", theta1_rad), ("theta2", theta2_rad)):
        if not math.isfinite(angle):
            raise RangingError(
                f"{name} = {angle!r} rad is not finite: check the tilt sensor reading",
                "non_finite_angle",
            )
        if not 0.0 < angle < math.pi:
            raise RangingError(
                f"{name} = {angle!r} rad is outside (0, pi): the ray must point in front of the "
                "baseline (angles are interior angles measured from the baseline, in radians)",
                "angle_out_of_range",
            )
    limit = math.pi - min_convergence_rad
    if theta1_rad + theta2_rad >= limit:
        convergence = math.pi - theta1_rad - theta2_rad
        raise RangingError(
            f"rays do not converge: theta1 + theta2 = {theta1_rad + theta2_rad!r} rad >= "
            f"pi - min_convergence = {limit!r} rad (angle at the object {convergence!r} rad < "
            f"{min_convergence_rad!r} rad); the rays are parallel or diverging, so the object is "
            "too far for this baseline or a tilt reading is wrong",
            "parallel_rays",
        )


def classify_angles(theta1_rad: float, theta2_rad: float) -> AngleCase:
    """The case of eq. 4.18 for two valid angles (see the module docstring)."""
    if abs(theta1_rad - math.pi / 2) <= RIGHT_ANGLE_TOLERANCE_RAD:
        return AngleCase.LEFT_RIGHT_ANGLE
    if abs(theta2_rad - math.pi / 2) <= RIGHT_ANGLE_TOLERANCE_RAD:
        return AngleCase.RIGHT_RIGHT_ANGLE
    if theta1_rad > math.pi / 2:
        return AngleCase.LEFT_OBTUSE
    if theta2_rad > math.pi / 2:
        return AngleCase.RIGHT_OBTUSE
    return AngleCase.BOTH_ACUTE


def solve_thesis_cases(
    theta1_rad: float, theta2_rad: float, baseline_m: float
) -> tuple[AngleCase, float, float]:
    """Eq. 4.18 in its tan-based case form: ``(case, X, H)`` in metres.

    The angles must already be valid (:func:`validate_angles`); S is ``hypot(X, H)``.
    """
    x = baseline_m
    case = classify_angles(theta1_rad, theta2_rad)
    if case is AngleCase.LEFT_RIGHT_ANGLE:
        return case, -0.5 * x, x * math.tan(theta2_rad)
    if case is AngleCase.RIGHT_RIGHT_ANGLE:
        return case, 0.5 * x, x * math.tan(theta1_rad)
    if case is AngleCase.BOTH_ACUTE:
        tan1, tan2 = math.tan(theta1_rad), math.tan(theta2_rad)
        foot_from_left = x * tan2 / (tan1 + tan2)
        return case, foot_from_left - 0.5 * x, foot_from_left * tan1
    if case is AngleCase.LEFT_OBTUSE:
        tan_exterior, tan2 = math.tan(math.pi - theta1_rad), math.tan(theta2_rad)
        beyond = x * tan2 / (tan_exterior - tan2)
        return case, -(0.5 * x + beyond), beyond * tan_exterior
    tan_exterior, tan1 = math.tan(math.pi - theta2_rad), math.tan(theta1_rad)
    beyond = x * tan1 / (tan_exterior - tan1)
    return case, 0.5 * x + beyond, beyond * tan_exterior


def solve_law_of_sines(
    theta1_rad: float, theta2_rad: float, baseline_m: float
) -> tuple[float, float]:
    """Eq. 4.18 in unified form: ``(X, H)`` in metres, for valid angles.

    ``H = x sin(theta1) sin(theta2) / sin(theta1 + theta2)``,
    ``X = (x/2) sin(theta2 - theta1) / sin(theta1 + theta2)``.
    """
    denominator = math.sin(theta1_rad + theta2_rad)
    height = baseline_m * math.sin(theta1_rad) * math.sin(theta2_rad) / denominator
    offset = 0.5 * baseline_m * math.sin(theta2_rad - theta1_rad) / denominator
    return offset, height


def range_jacobian(theta1_rad: float, theta2_rad: float, baseline_m: float) -> np.ndarray:
    """First-order sensitivities, ``(3, 3)`` float64.

    Rows ``(X, H, S)`` in metres; columns ``(theta1, theta2, baseline)``: metres per radian for
    the angles, dimensionless for the baseline. For valid angles only.
    """
    x = baseline_m
    sin1, cos1 = math.sin(theta1_rad), math.cos(theta1_rad)
    sin2, cos2 = math.sin(theta2_rad), math.cos(theta2_rad)
    denominator_sq = math.sin(theta1_rad + theta2_rad) ** 2
    offset, height = solve_law_of_sines(theta1_rad, theta2_rad, baseline_m)
    distance = math.hypot(offset, height)
    d_offset = (-x * sin2 * cos2 / denominator_sq, x * sin1 * cos1 / denominator_sq, offset / x)
    d_height = (x * sin2 * sin2 / denominator_sq, x * sin1 * sin1 / denominator_sq, height / x)
    d_range = tuple(
        (offset * a + height * b) / distance for a, b in zip(d_offset, d_height, strict=True)
    )
    return np.array([d_offset, d_height, d_range], dtype=np.float64)


def _check_sigma(name: str, value: float) -> None:
    if not math.isfinite(value) or value < 0.0:
        raise RangingError(f"{name} = {value!r} must be finite and >= 0", "bad_sigma")


def triangulate(
    theta1_rad: float,
    theta2_rad: float,
    baseline_m: float,
    *,
    theta1_sigma_rad: float = 0.0,
    theta2_sigma_rad: float = 0.0,
    baseline_sigma_m: float = 0.0,
    min_convergence_rad: float = DEFAULT_MIN_CONVERGENCE_RAD,
) -> RangeResult:
    """Range of an object from the two cameras' angles (eq. 4.18); raises :class:`RangingError`.

    Args:
        theta1_rad, theta2_rad: interior angles at camera 1 (left) and camera 2 (right) between
            the baseline and the ray to the object, radians, each in ``(0, pi)``.
        baseline_m: distance ``x`` between the cameras, metres.
        theta1_sigma_rad, theta2_sigma_rad: independent standard deviations of the angles.
        baseline_sigma_m: standard deviation of the baseline, metres.
        min_convergence_rad: reject when ``theta1 + theta2 >= pi - min_convergence_rad``.

    Returns:
        A valid :class:`RangeResult`; sigmas are first-order (Jacobian) propagation.
    """
    validate_angles(theta1_rad, theta2_rad, baseline_m, min_convergence_rad)
    _check_sigma("theta1_sigma_rad", theta1_sigma_rad)
    _check_sigma("theta2_sigma_rad", theta2_sigma_rad)
    _check_sigma("baseline_sigma_m", baseline_sigma_m)
    offset, height = solve_law_of_sines(theta1_rad, theta2_rad, baseline_m)
    jacobian = range_jacobian(theta1_rad, theta2_rad, baseline_m)
    sigmas = np.array([theta1_sigma_rad, theta2_sigma_rad, baseline_sigma_m])
    height_sigma, range_sigma = np.sqrt(((jacobian[1:] * sigmas) ** 2).sum(axis=1))
    return RangeResult(
        range_m=math.hypot(offset, height),
        perpendicular_distance_m=height,
        offset_m=offset,
        range_sigma_m=float(range_sigma),
        perpendicular_sigma_m=float(height_sigma),
        theta1_rad=theta1_rad,
        theta2_rad=theta2_rad,
    )


def try_triangulate(
    theta1_rad: float,
    theta2_rad: float,
    baseline_m: float,
    *,
    theta1_sigma_rad: float = 0.0,
    theta2_sigma_rad: float = 0.0,
    baseline_sigma_m: float = 0.0,
    min_convergence_rad: float = DEFAULT_MIN_CONVERGENCE_RAD,
) -> RangeResult:
    """:func:`triangulate` for a per-frame pipeline: never raises for bad inputs.

    A failure gives ``valid=False``, NaN lengths and the error's message and code in ``reason``
    and ``code``.
    """
    try:
        return triangulate(
            theta1_rad,
            theta2_rad,
            baseline_m,
            theta1_sigma_rad=theta1_sigma_rad,
            theta2_sigma_rad=theta2_sigma_rad,
            baseline_sigma_m=baseline_sigma_m,
            min_convergence_rad=min_convergence_rad,
        )
    except RangingError as err:
        nan = math.nan
        return RangeResult(
            range_m=nan,
            perpendicular_distance_m=nan,
            offset_m=nan,
            range_sigma_m=nan,
            perpendicular_sigma_m=nan,
            theta1_rad=theta1_rad,
            theta2_rad=theta2_rad,
            valid=False,
            reason=str(err),
            code=err.code,
        )
