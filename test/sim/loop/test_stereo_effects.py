"""The stereo model's effects against surveys made from 3-D geometry (survey_geometry.py,
independent of rig_errors.py): conventions, recovery of each rig error, the noise scale.
References: the geometry's own ranges and the errors put into it."""

from __future__ import annotations

import numpy as np
import pytest
from survey_geometry import geometric_survey

from dragline_perception.loop_models import StereoRangingModel
from dragline_perception.ranging.errors import RangingError
from dragline_perception.ranging.rig_errors import RigErrors, ranges
from dragline_sim.errors import ConfigError
from dragline_sim.loop.fit import fit

NO_NOISE = {"pixel_noise_px": 0.0, "tilt_noise_rad": 0.0, "survey_noise_m": 0.0}
ERRORS = {  # effect: (parameter, true value)
    "tilt_bias": ("tilt_bias_rad", 0.0087),
    "tilt_bias_difference": ("tilt_bias_difference_rad", 0.004),
    "tilt_scale": ("tilt_scale_error", 0.005),
    "baseline_error": ("baseline_error_m", 0.6),
    "lens_distortion": ("radial_distortion_k1", 0.3),
    "mounting_offset": ("forward_offset_m", 3.0),
    "left_principal_point": ("left_cx_offset_px", 12.0),
    "right_principal_point": ("right_cx_offset_px", -9.0),
    "camera_time_offset": ("right_exposure_delay_s", 0.05),
}


def _model(data) -> StereoRangingModel:
    return StereoRangingModel(data.model_config, tuple(c.name for c in data.conditions))


def test_the_model_reproduces_the_geometry_without_errors() -> None:
    data, truth, _ = geometric_survey(0, **NO_NOISE)
    predicted = _model(data).predict(data.condition_values(), {}, ())
    np.testing.assert_allclose(predicted, truth["range_m"], rtol=1e-6)
    assert np.ptp(truth["left_tilt_rad"]) > 0.5  # tilts vary widely


def test_all_effects_together_reproduce_the_geometry() -> None:
    """Every error at once, the model given every effect with the true values: the same
    ranges (the effects' conventions and their combination)."""
    values = dict(ERRORS.values())
    data, truth, _ = geometric_survey(1, **NO_NOISE, **values)
    predicted = _model(data).predict(data.condition_values(), values, tuple(ERRORS))
    np.testing.assert_allclose(predicted, truth["range_m"], rtol=1e-6)


@pytest.mark.parametrize("effect", list(ERRORS))
def test_each_rig_error_alone_is_recovered(effect: str) -> None:
    name, value = ERRORS[effect]
    data, _, _ = geometric_survey(2, rows=80, **NO_NOISE, **{name: value})
    result = fit(_model(data), data, (effect,))
    assert result.params[name] == pytest.approx(value, rel=0.02)


def test_tilt_bias_and_baseline_error_are_recovered_jointly() -> None:
    values = {"tilt_bias_rad": 0.0087, "baseline_error_m": 0.6}
    data, _, _ = geometric_survey(3, rows=80, **NO_NOISE, **values)
    result = fit(_model(data), data, ("tilt_bias", "baseline_error"))
    for name, value in values.items():
        assert result.params[name] == pytest.approx(value, rel=0.05)


def test_noise_scale_grows_as_range_squared() -> None:
    data, _, _ = geometric_survey(4, rows=20)
    model = _model(data)
    observed = np.array([50.0, 100.0, 200.0])
    conditions = {k: v[:3] for k, v in data.condition_values().items()}
    scale = model.noise_scale(conditions, observed)
    np.testing.assert_allclose(scale / scale[0], (observed / observed[0]) ** 2)
    # and it is the size of the range noise per pixel: S^2 / (B fx) at 100 m is 0.30 m
    assert scale[1] == pytest.approx(100.0**2 / (30.0 * 1116.0))


def test_noise_scale_matches_the_spread_of_ranges() -> None:
    """Pixel noise alone: the spread of the range errors, near against far, follows S^2."""
    data, truth, _ = geometric_survey(5, rows=400, tilt_noise_rad=0.0, survey_noise_m=0.0)
    model = _model(data)
    error = model.predict(data.condition_values(), {}, ()) - truth["range_m"]
    z = error / model.noise_scale(data.condition_values(), truth["range_m"])
    near = truth["range_m"] < 120.0
    far = truth["range_m"] > 200.0
    assert np.std(z[near]) == pytest.approx(np.std(z[far]), rel=0.3)
    assert np.std(error[far]) > 4.0 * np.std(error[near])


def test_the_time_offset_needs_the_speed_column() -> None:
    data, _, _ = geometric_survey(6, rows=10, **NO_NOISE)
    bare = StereoRangingModel(data.model_config)
    assert "camera_time_offset" not in [e.name for e in bare.effects]
    assert "camera_time_offset" in [e.name for e in _model(data).effects]
    with pytest.raises(ConfigError, match="lateral_speed_mps"):
        bare.predict(data.condition_values(), {}, ("camera_time_offset",))
    conditions = {k: v for k, v in data.condition_values().items() if k != "lateral_speed_mps"}
    with pytest.raises(ConfigError, match="lateral_speed_mps"):
        _model(data).predict(conditions, {"right_exposure_delay_s": 0.1}, ("camera_time_offset",))
    with pytest.raises(RangingError, match="lateral_speed_mps"):
        ranges(
            data.table["left_u_px"], data.table["right_u_px"], data.table["left_tilt_rad"],
            data.table["right_tilt_rad"], baseline_m=30.0, fx_px=1116.0, cx_px=319.5,
            errors=RigErrors(right_exposure_delay_s=0.1),
        )  # fmt: skip


def test_every_effect_says_what_else_would_show_it() -> None:
    data, _, _ = geometric_survey(7, rows=10)
    assert all(e.observable for e in _model(data).effects)
