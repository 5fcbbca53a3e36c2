"""``stereo_ranging``, the loop model of the stereo rig: the thesis's two-camera range (eq. 4.18)
from box columns and tilt readings, with the rig errors of
:mod:`dragline_perception.ranging.rig_errors` as effects. It lives in perception (it needs the
ranging code) and reaches ``dragline loop`` through the ``dragline.loop_models`` entry point in
``setup.py``, so ``dragline_sim`` never imports ``dragline_perception``.

Every effect's parameters map onto :class:`RigErrors` fields, so any set of effects applies
together: ``tilt_bias`` and ``tilt_bias_difference`` add (left bias = common + d/2, right =
common - d/2), the others are independent fields. ``camera_time_offset`` is offered only for
a dataset with a ``lateral_speed_mps`` condition column (each object's speed along the
baseline): without it a delay between the exposures cannot be told from anything.

Noise (:meth:`StereoRangingModel.noise_scale`): the readings' errors are angles (a column
error of ``sigma_px`` is ``sigma_px / fx`` rad of bearing; a tilt sensor's noise is rad of
tilt), and eq. 4.18 turns an angle error ``d(theta)`` into a range error ``dS ~ S^2 / x
d(theta)`` (``dH/dtheta1 = x sin^2(theta2) / sin^2(theta1 + theta2)`` with
``sin(theta1 + theta2) ~ x / S`` and ``sin(theta2) ~ 1`` for ``S >> x``), so a row's range
noise grows as ``S^2 / x``.
"""

from __future__ import annotations

import numpy as np

from dragline_sim.errors import ConfigError
from dragline_sim.loop.model import (
    Effect,
    LoopModel,
    Parameter,
    as_effects,
    need_columns,
    need_setting,
)

SPEED_COLUMN = "lateral_speed_mps"
TILT_OBSERVABLE = (
    "the lateral position of every object and the bearing of a target at a known bearing"
)


class StereoRangingModel(LoopModel):
    name = "stereo_ranging"
    description = (
        "range of each matched object by eq. 4.18 from the box centre columns and the tilt "
        "readings of a rig of nominal baseline and intrinsics"
    )
    COLUMNS = ("left_u_px", "right_u_px", "left_tilt_rad", "right_tilt_rad")

    def __init__(self, config: dict, columns: tuple[str, ...] = ()) -> None:
        """``config``: the dataset's ``[model]`` table; ``columns``: its condition columns
        (the effects that need a column are offered only when it is there)."""
        self.baseline_m = float(need_setting(config, "baseline_m", self.name))
        self.fx_px = float(need_setting(config, "fx_px", self.name))
        self.cx_px = float(need_setting(config, "cx_px", self.name))
        if not (self.baseline_m > 0 and self.fx_px > 0):
            raise ConfigError(f"model {self.name}: baseline_m and fx_px must be positive")
        self.effects = _effects(self.baseline_m, SPEED_COLUMN in columns)

    def effect(self, name: str) -> Effect:
        if name == "camera_time_offset" and all(e.name != name for e in self.effects):
            raise ConfigError(
                f"model {self.name}: effect camera_time_offset needs the condition column "
                f"{SPEED_COLUMN!r} (each object's speed along the baseline, m/s); declare it"
            )
        return super().effect(name)

    def rig_errors(self, params: dict[str, float], effects):
        """The :class:`RigErrors` of the named effects, with their values in ``params`` (a
        parameter missing there takes its initial value; parameters of effects not named
        are not applied)."""
        from dragline_perception.ranging.rig_errors import RigErrors

        values = {}
        for name in as_effects(effects):
            for p in self.effect(name).parameters:
                values[p.name] = float(params.get(p.name, p.initial))
        common = values.pop("tilt_bias_rad", 0.0)
        half = 0.5 * values.pop("tilt_bias_difference_rad", 0.0)
        return RigErrors(
            left_tilt_bias_rad=common + half, right_tilt_bias_rad=common - half, **values
        )

    def predict(self, conditions, params, effects):
        from dragline_perception.ranging.rig_errors import ranges

        need_columns(conditions, self.COLUMNS, self.name)
        errors = self.rig_errors(params, effects)
        speed = None
        if errors.right_exposure_delay_s != 0.0:
            need_columns(conditions, (SPEED_COLUMN,), self.name)
            speed = conditions[SPEED_COLUMN]
        return ranges(
            conditions["left_u_px"],
            conditions["right_u_px"],
            conditions["left_tilt_rad"],
            conditions["right_tilt_rad"],
            baseline_m=self.baseline_m,
            fx_px=self.fx_px,
            cx_px=self.cx_px,
            errors=errors,
            lateral_speed_mps=speed,
        )

    def noise_scale(self, conditions, observed):
        """``S^2 / (x fx)`` (n,), metres: the range error of each row per pixel of column
        error (or per ``1 / fx`` rad of tilt error), from its observed range ``S`` and the
        nominal baseline ``x`` (module docstring). Proportional to the row's noise sd."""
        distance = np.maximum(np.abs(np.asarray(observed, float)), 1e-3 * self.baseline_m)
        return distance**2 / (self.baseline_m * self.fx_px)


def _effects(baseline_m: float, with_speed: bool) -> tuple[Effect, ...]:
    b = baseline_m
    principal_point = "a target at a known bearing (its column against the principal point)"
    effects = (
        Effect(
            "tilt_bias",
            "both tilt sensors read off by the same constant (true tilt = reading + bias: "
            "a zero error common to the rig, e.g. its reference level)",
            (Parameter("tilt_bias_rad", 0.0, -0.05, 0.05, "rad"),),
            TILT_OBSERVABLE,
        ),
        Effect(
            "tilt_bias_difference",
            "the left sensor reads d/2 low and the right d/2 high (true tilts = readings "
            "+ d/2 and - d/2): a relative zero error between the two sensors",
            (Parameter("tilt_bias_difference_rad", 0.0, -0.05, 0.05, "rad"),),
            TILT_OBSERVABLE,
        ),
        Effect(
            "tilt_scale",
            "both tilt sensors have a gain error (true tilt = reading (1 + error))",
            (Parameter("tilt_scale_error", 0.0, -0.02, 0.02),),
            "ranges at tilts far apart (a gain error grows with the tilt, a bias does not), "
            "and the bearing of a target at a known bearing",
        ),
        Effect(
            "baseline_error",
            "the cameras are not the nominal baseline apart",
            (Parameter("baseline_error_m", 0.0, -0.2 * b, 0.2 * b, "m"),),
            "ranges in a second, much nearer or farther band (a baseline error scales range, "
            "a tilt bias grows as range^2), or the baseline taped",
        ),
        Effect(
            "lens_distortion",
            "one radial distortion term on the bearing (x_true = x (1 + k1 x^2))",
            (Parameter("radial_distortion_k1", 0.0, -0.5, 0.5),),
            "objects near the image edges against ones at the centre (a calibration target "
            "across the whole image)",
        ),
        Effect(
            "mounting_offset",
            "the cameras sit ahead of the line the ranges were surveyed from",
            (Parameter("forward_offset_m", 0.0, -10.0, 10.0, "m"),),
            "ranges of very near objects (a fixed offset matters most there), or the "
            "cameras' position taped from the survey point",
        ),
        Effect(
            "left_principal_point",
            "the left camera's principal point is off its nominal column (true cx = "
            "nominal + offset)",
            (Parameter("left_cx_offset_px", 0.0, -40.0, 40.0, "px"),),
            principal_point,
        ),
        Effect(
            "right_principal_point",
            "the right camera's principal point is off its nominal column (true cx = "
            "nominal + offset)",
            (Parameter("right_cx_offset_px", 0.0, -40.0, 40.0, "px"),),
            principal_point,
        ),
    )
    if not with_speed:
        return effects
    return (
        *effects,
        Effect(
            "camera_time_offset",
            "the right image is exposed later than the left (by the delay; negative: "
            "earlier), so an object moving along the baseline is seen by the right camera "
            "where it has moved to",
            (Parameter("right_exposure_delay_s", 0.0, -0.2, 0.2, "s"),),
            "objects at rest (no motion, no error) against moving ones",
        ),
    )
