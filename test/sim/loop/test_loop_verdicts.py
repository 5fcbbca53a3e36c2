"""The loop's verdicts on stereo surveys with effects nobody declared.

The surveys come from :func:`survey_geometry.geometric_survey`: objects placed in 3-D, seen by
two rotated pinhole cameras, with the rig's error put into the physical set-up (a sensor that
reads low, cameras further apart, a late exposure of a moving object...). It does not use
``rig_errors.py`` or ``dragline_perception.ranging``, so a convention error there would show
here. References: the errors put into the geometry, and the outlier rows the generator spoiled.
"""

from __future__ import annotations

import json
import math

import pytest
from survey_geometry import geometric_survey

from dragline_sim.loop.cli import main as loop_main
from dragline_sim.loop.dataset import write_dataset
from dragline_sim.loop.decide import NONE_SUPPORTED, DecisionRule, run_loop
from dragline_sim.loop.models import model_for

ALPHA = DecisionRule().alpha


def _loop(robust: bool = False, **survey):
    data, truth, outliers = geometric_survey(**survey)
    rule = DecisionRule(loss="huber") if robust else DecisionRule()
    return run_loop(model_for(data), data, rule).figures(), truth, outliers


SINGLE = [
    ("tilt_bias", {"tilt_bias_rad": math.radians(0.2)}, "tilt_bias_rad"),
    ("baseline_error", {"baseline_error_m": 0.3}, "baseline_error_m"),
    ("tilt_scale", {"tilt_scale_error": 0.004}, "tilt_scale_error"),
    ("right_principal_point", {"right_cx_offset_px": 12.0}, "right_cx_offset_px"),
    ("camera_time_offset", {"right_exposure_delay_s": 0.06}, "right_exposure_delay_s"),
]


@pytest.mark.parametrize(("effect", "errors", "parameter"), SINGLE, ids=[s[0] for s in SINGLE])
def test_a_single_listed_effect_is_named_and_sized_within_10_percent(
    effect: str, errors: dict, parameter: str
) -> None:
    figures, truth, _ = _loop(seed=0, **errors)
    assert figures["chosen_effect"] == effect, figures["verdict"]
    assert figures["chosen_effects"] == [effect]
    assert figures["effect_parameters"][parameter] == pytest.approx(truth[parameter], rel=0.10)
    assert figures["effect_status"] == {effect: "cause"}
    assert figures["unexplained_structure"] == []
    assert figures["error_after"] < 0.5 * figures["error_before"]


def test_control_surveys_support_nothing_and_rarely_flag_structure() -> None:
    """Five clean surveys and one with 5 % gross outliers (least squares, as a user would run
    it first): none supported on each; unexplained structure on no more of them than alpha
    allows (with alpha = 0.05 over six surveys, two flagged would have a 3 % chance)."""
    flagged = 0
    surveys = [{"seed": seed} for seed in range(5)] + [{"seed": 5, "outlier_fraction": 0.05}]
    for survey in surveys:
        figures, _, outliers = _loop(**survey)
        assert figures["chosen_effect"] == NONE_SUPPORTED, (survey, figures["verdict"])
        assert figures["chosen_effects"] == [] and figures["effect_status"] == {}
        flagged += bool(figures["unexplained_structure"])
        # least squares only points at far rows, and suggests the robust loss
        assert set(figures["suspected_outliers"]) == set(outliers)
        assert ("--robust" in figures["verdict"]) == (len(outliers) > 0)
    assert flagged <= 1


def test_two_listed_effects_at_once_are_both_named_and_sized() -> None:
    figures, truth, _ = _loop(seed=0, tilt_bias_rad=math.radians(0.2), baseline_error_m=0.3)
    assert sorted(figures["chosen_effects"]) == ["baseline_error", "tilt_bias"], figures["verdict"]
    for name in ("tilt_bias_rad", "baseline_error_m"):
        assert figures["effect_parameters"][name] == pytest.approx(truth[name], rel=0.25)
    assert len(figures["steps"]) >= 2 and figures["unexplained_structure"] == []
    assert figures["indistinguishable"] == []


def test_an_effect_outside_the_library_is_not_named_as_a_cause() -> None:
    """A tilt bias that drifts linearly with time (0 to 0.3 degrees over the survey): no effect
    of the library is that; a constant bias mimics its mean. The verdict names no cause and
    says the residuals still follow time."""
    figures, _, _ = _loop(seed=0, tilt_bias_drift_rad_per_s=math.radians(0.3) / 600.0)
    assert "cause" not in figures["effect_status"].values(), figures["verdict"]
    variables = {u["variable"] for u in figures["unexplained_structure"]}
    assert "time_s" in variables, figures["unexplained_structure"]
    time_entry = next(u for u in figures["unexplained_structure"] if u["variable"] == "time_s")
    assert time_entry["p_holm"] < ALPHA and time_entry["empirical_gain"] > 0
    assert "library lacks an effect" in figures["verdict"]


def test_tilt_bias_with_outliers_under_the_robust_loss_is_sized_and_lists_them() -> None:
    figures, truth, outliers = _loop(robust=True, seed=0, tilt_bias_rad=math.radians(0.3),
                                     outlier_fraction=0.05)  # fmt: skip
    assert figures["chosen_effect"] == "tilt_bias", figures["verdict"]
    assert figures["effect_parameters"]["tilt_bias_rad"] == pytest.approx(
        truth["tilt_bias_rad"], rel=0.10
    )
    assert len(outliers) > 0 and set(outliers) <= set(figures["outliers"])
    assert len(figures["outliers"]) <= len(outliers) + 2  # few clean rows rejected
    assert figures["weights"]["loss"] == "huber"


def test_effects_the_ranges_cannot_tell_apart_are_reported_as_indistinguishable() -> None:
    """A right camera's principal point 12 px off, seen only near the image centre (bearings
    within 2 degrees of it): its range error is that of a right tilt-sensor bias, and of half
    that bias on both sensors. The verdict names no single cause and says what would."""
    figures, _, _ = _loop(seed=1, rows=80, right_cx_offset_px=12.0, max_bearing_deg=8.0,
                          aim_error_deg=1.0)  # fmt: skip
    assert figures["chosen_effect"].startswith("indistinguishable: "), figures["verdict"]
    group = figures["indistinguishable"][0]
    assert "right_principal_point" in group and len(group) >= 2
    assert "a measurement would separate them" in figures["verdict"]


def test_the_cli_writes_the_new_keys_and_opens_the_report_with_the_verdict(tmp_path) -> None:
    data, _, outliers = geometric_survey(seed=2, tilt_bias_rad=math.radians(0.3),
                                         outlier_fraction=0.05)  # fmt: skip
    folder = write_dataset(tmp_path / "survey", data)
    out = tmp_path / "report"
    assert loop_main(["run", str(folder), "--out", str(out), "--robust"]) == 0
    figures = json.loads((out / "figures.json").read_text())
    for key in ("chosen_effect", "chosen_effects", "steps", "indistinguishable",
                "unexplained_structure", "weights", "outliers"):  # fmt: skip
        assert key in figures, key
    assert figures["weights"]["kind"] == "model noise scale"
    assert set(outliers) <= set(figures["outliers"])
    report = (out / "report.md").read_text().splitlines()
    assert report[2].startswith("**Verdict: tilt_bias.** Effects chosen: tilt_bias")
