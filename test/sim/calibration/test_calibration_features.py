"""Features of thesis 3.2.4 against the thesis's own printed values (Table 3.3, Appendix B)."""

from __future__ import annotations

import numpy as np
import pytest

from dragline_sim.calibration import (
    FEATURE_NAMES,
    FEATURE_NAMES_WITHOUT_RESILIENT,
    CalibrationDataError,
    features_from_si,
    read_appendix_b_csv,
    thesis_features,
    thesis_shear_modulus,
)
from dragline_sim.calibration.reference import TABLE_3_3_FEATURES, TABLE_3_3_INPUTS
from dragline_sim.errors import ConfigError

HALF_ULP = 0.0005 + 1e-12  # Table 3.3 prints three decimals


def _table_3_3(v_pr: float) -> dict[str, float]:
    t = TABLE_3_3_INPUTS
    m = thesis_features(
        t["youngs_gpa"], v_pr, t["friction_coefficient"], resilient_gpa=t["resilient_gpa"]
    )
    return dict(zip(m.names, m.values[0], strict=True))


def test_features_independent_of_v_pr_match_table_3_3():
    got = _table_3_3(TABLE_3_3_INPUTS["v_pr"])
    for name in ("fric_coeff_sq", "res_modulus_gpa_sq", "yng_modulus_gpa_sq"):
        assert got[name] == pytest.approx(TABLE_3_3_FEATURES[name], abs=HALF_ULP), name


def test_table_3_3_shear_terms_were_computed_with_v_pr_of_minus_0_35():
    # The printed E_sm 0.215, (E_sm)^2 0.046 and |product| 0.020 all follow from v_pr = -0.35;
    # the printed v_pr -0.360 gives 0.219, 0.048 and 0.021: Table 3.3 is not self-consistent.
    at_035 = _table_3_3(-0.35)
    at_036 = _table_3_3(-0.36)
    for name in ("shear_modulus_gpa", "shear_modulus_gpa_sq"):
        assert at_035[name] == pytest.approx(TABLE_3_3_FEATURES[name], abs=HALF_ULP), name
        assert abs(at_036[name] - TABLE_3_3_FEATURES[name]) > HALF_ULP, name
    assert abs(at_035["fric_res_yng_psn"]) == pytest.approx(0.020, abs=HALF_ULP)
    assert at_036["shear_modulus_gpa"] == pytest.approx(0.28 / 1.28)
    # eq. 3.27's product keeps v_pr's sign; Table 3.3 prints it positive.
    assert at_036["fric_res_yng_psn"] == pytest.approx(-0.87 * 0.235 * 0.28 * 0.36)


def test_shear_modulus_is_eq_3_27_with_the_thesis_sign():
    # E_ym / (2 (1 + v_pr)) with v_pr = -nu, i.e. E / (2 (1 - nu)); not the elastic E / (2 (1 + nu))
    assert thesis_shear_modulus(0.261, -0.58) == pytest.approx(0.261 / 0.84)
    with pytest.raises(CalibrationDataError, match="above -1"):
        thesis_shear_modulus(0.2, -1.0)


def test_appendix_b_shear_column_is_eq_3_27_of_its_rounded_v_pr():
    table = read_appendix_b_csv()
    e_ym, v = table.column("youngs_modulus_gpa"), table.column("poisson_ratio_thesis")
    computed = thesis_shear_modulus(e_ym, v)
    # v_pr is printed to 0.01: allow its rounding (dE_sm/dv = -E_sm/(1+v)) and E_sm's to 0.001
    allowed = 0.005 * computed / (1 + v) + 0.0005 + 0.0005 * computed / e_ym
    assert np.all(np.abs(computed - table.column("shear_modulus_gpa")) <= allowed * 1.05)
    # the elastic reading E / (2 (1 + nu)) is far off
    assert np.all(np.abs(e_ym / (2 * (1 - v)) - table.column("shear_modulus_gpa")) > 0.05)


def test_si_properties_map_to_thesis_units_and_sign():
    si = features_from_si(0.28e9, 0.36, 0.87, resilient_modulus=0.235e9)
    thesis = thesis_features(0.28, -0.36, 0.87, resilient_gpa=0.235)
    assert si.names == FEATURE_NAMES
    np.testing.assert_allclose(si.values, thesis.values, rtol=1e-12)
    assert si.column("psn_ratio")[0] == -0.36


def test_without_resilient_modulus_the_three_e_rm_terms_are_left_out():
    m = features_from_si([0.2e9, 0.3e9], [0.4, 0.5], [0.3, 0.4])
    assert m.names == FEATURE_NAMES_WITHOUT_RESILIENT
    assert m.values.shape == (2, 7)
    assert not {"res_modulus_gpa", "res_modulus_gpa_sq", "fric_res_yng_psn"} & set(m.names)


def test_given_shear_modulus_is_used_as_is():
    m = thesis_features([0.3], [-0.5], [0.4], shear_gpa=[0.31])
    assert m.column("shear_modulus_gpa")[0] == 0.31
    assert m.column("shear_modulus_gpa_sq")[0] == pytest.approx(0.31**2)


def test_bad_properties_raise_config_errors():
    with pytest.raises(ConfigError, match="one length"):
        thesis_features([0.2, 0.3], [-0.4], [0.3, 0.3])
    with pytest.raises(ConfigError, match="non-finite"):
        thesis_features([np.nan], [-0.4], [0.3])
