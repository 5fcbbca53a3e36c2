"""Properties of triaxial curves (thesis eq. 3.23-3.27) and the Mohr-Coulomb fit.

References: the analytic response of a linear-elastic, perfectly plastic solid in a triaxial
compression test (under constant lateral stress, d sigma_a / d eps_a = E and
d eps_r / d eps_a = -nu while elastic; sigma_1 - sigma_3 = 2 p_c sin(phi) / (1 - sin(phi)) at
failure for a cohesionless Mohr-Coulomb material); the Mohr-Coulomb relation
sigma_1 = N sigma_3 + 2 c sqrt(N), N = (1 + sin phi) / (1 - sin phi); and the thesis's own
Tables 3.3 and 3.4 for the sign of v_pr and the form of eq. 3.27.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dragline_sim.errors import ConfigError
from dragline_sim.triaxial.loading import (
    QuasiStaticError,
    QuasiStaticWarning,
    check_requested_rate,
    inertial_number,
)
from dragline_sim.triaxial.properties import (
    PropertyError,
    centred_mean,
    elastic_shear_modulus,
    friction_coefficient,
    mohr_coulomb,
    poisson_from_thesis,
    resilient_modulus,
    thesis_poisson_ratio,
    thesis_shear_modulus,
    triaxial_properties,
)
from dragline_sim.triaxial.settings import TriaxialSettings

E = 0.8e9  # Pa
NU = 0.27
PHI_DEG = 28.0
P_C = 2e6  # Pa


def elastic_plastic_curve(noise_pa: float = 0.0, seed: int = 0):
    """eps_a, eps_r, sigma_a of a linear-elastic, perfectly plastic specimen: elastic up to the
    Mohr-Coulomb failure deviator, then constant stress and dilation (eps_r falls faster)."""
    sin_phi = math.sin(math.radians(PHI_DEG))
    q_f = 2.0 * P_C * sin_phi / (1.0 - sin_phi)
    eps_y = q_f / E
    eps_a = np.linspace(0.0, 10.0 * eps_y, 2001)
    q = np.minimum(E * eps_a, q_f)
    eps_r = np.where(eps_a <= eps_y, -NU * eps_a, -NU * eps_y - 0.8 * (eps_a - eps_y))
    rng = np.random.default_rng(seed)
    sigma_a = P_C + q + noise_pa * rng.standard_normal(eps_a.shape)
    return eps_a, eps_r, sigma_a, q_f


def test_elastic_perfectly_plastic_curve_gives_back_e_nu_and_mu_f() -> None:
    eps_a, eps_r, sigma_a, q_f = elastic_plastic_curve()
    props = triaxial_properties(eps_a, eps_r, sigma_a, P_C)
    assert props.youngs_modulus_pa == pytest.approx(E, rel=1e-9)
    assert props.resilient_modulus_pa == pytest.approx(E, rel=1e-9)
    assert props.poisson_ratio == pytest.approx(NU, rel=1e-9)
    assert props.thesis_poisson_ratio == pytest.approx(-NU, rel=1e-9)
    assert props.peak_deviatoric_stress_pa == pytest.approx(q_f, rel=1e-12)
    assert props.friction_coefficient == pytest.approx(math.sin(math.radians(PHI_DEG)), rel=1e-12)
    assert props.friction_angle_deg == pytest.approx(PHI_DEG, rel=1e-9)
    assert props.elastic_shear_modulus_pa == pytest.approx(E / (2 * (1 + NU)), rel=1e-9)
    assert props.shear_modulus_pa == pytest.approx(E / (2 * (1 - NU)), rel=1e-9)
    assert props.modulus_record_count > 50


def test_noisy_curve_still_gives_its_properties_within_a_few_percent() -> None:
    eps_a, eps_r, sigma_a, q_f = elastic_plastic_curve(noise_pa=0.02 * P_C)
    props = triaxial_properties(eps_a, eps_r, sigma_a, P_C, smoothing_window=41)
    assert props.youngs_modulus_pa == pytest.approx(E, rel=0.03)
    assert props.peak_deviatoric_stress_pa == pytest.approx(q_f, rel=0.01)


def test_friction_coefficient_is_sin_phi_of_the_mohr_circle() -> None:
    sigma_3, sigma_1 = 1e6, 4.2e6
    mu_f = friction_coefficient(sigma_1 - sigma_3, sigma_3)
    assert mu_f == pytest.approx((sigma_1 - sigma_3) / (sigma_1 + sigma_3), rel=1e-12)
    assert mu_f == pytest.approx((sigma_1 - sigma_3) / (2 * (0.5 * (sigma_1 - sigma_3) + sigma_3)))


def test_poisson_sign_mapping_to_the_thesis() -> None:
    # Table 3.4: the thesis's v_pr = -0.43 is "0.43, in the typical 0.1-0.5 range"
    assert poisson_from_thesis(-0.43) == pytest.approx(0.43)
    assert thesis_poisson_ratio(0.43) == pytest.approx(-0.43)
    # a specimen that bulges (eps_r < 0 while eps_a > 0, compression positive) has nu > 0
    eps_a, eps_r, sigma_a, _ = elastic_plastic_curve()
    assert eps_r[10] < 0 < eps_a[10]
    assert triaxial_properties(eps_a, eps_r, sigma_a, P_C).poisson_ratio > 0


def test_shear_modulus_follows_the_thesis_tables() -> None:
    # Table 3.3: E_ym 0.280, v_pr -0.360 -> E_sm 0.215 (printed); Table 3.4: 0.257, -0.43 -> 0.225
    assert thesis_shear_modulus(0.280, -0.360) == pytest.approx(0.215, rel=0.02)
    assert thesis_shear_modulus(0.257, -0.43) == pytest.approx(0.225, rel=0.005)
    # the elastic G with the conventional nu is a different, smaller number
    assert elastic_shear_modulus(0.280, 0.360) == pytest.approx(0.103, rel=0.01)


def test_mohr_coulomb_fit_gives_back_angle_and_cohesion() -> None:
    phi, c = math.radians(32.0), 0.4e6
    n_phi = (1 + math.sin(phi)) / (1 - math.sin(phi))
    p_c = np.array([1e6, 2e6, 3e6])
    q_f = (n_phi - 1) * p_c + 2 * c * math.sqrt(n_phi)
    fit = mohr_coulomb(p_c, q_f)
    assert fit.friction_angle_deg == pytest.approx(32.0, rel=1e-9)
    assert fit.cohesion_pa == pytest.approx(c, rel=1e-9)
    assert fit.slope == pytest.approx(n_phi - 1, rel=1e-9)
    assert fit.r_squared == pytest.approx(1.0)


def test_cohesionless_envelope_has_zero_cohesion_and_the_tests_angle() -> None:
    sin_phi = math.sin(math.radians(25.0))
    p_c = np.array([1e6, 2e6, 3e6])
    q_f = 2 * p_c * sin_phi / (1 - sin_phi)
    fit = mohr_coulomb(p_c, q_f)
    assert fit.friction_angle_deg == pytest.approx(25.0, rel=1e-9)
    assert abs(fit.cohesion_pa) < 1e-6
    for q, p in zip(q_f, p_c, strict=True):
        assert friction_coefficient(q, p) == pytest.approx(sin_phi)


def test_mohr_coulomb_needs_two_pressures() -> None:
    with pytest.raises(PropertyError, match="two or more"):
        mohr_coulomb([1e6, 1e6], [2e6, 2.1e6])


def test_too_few_records_in_the_modulus_range_is_an_error_that_says_what_to_do() -> None:
    eps_a = np.array([0.0, 0.001, 0.002, 0.003])
    sigma_a = P_C + np.array([0.0, 1e6, 2e6, 2e6])
    with pytest.raises(PropertyError, match="record_strain_interval"):
        triaxial_properties(eps_a, -0.3 * eps_a, sigma_a, P_C)


def test_resilient_modulus_is_the_secant_at_half_the_peak() -> None:
    eps_a = np.array([0.0, 0.001, 0.002, 0.004, 0.008])
    q = np.array([0.0, 0.6e6, 1.0e6, 1.6e6, 2.0e6])  # half the peak (1 MPa) at eps 0.002
    assert resilient_modulus(eps_a, q, 2.0e6, 0.5) == pytest.approx(1.0e6 / 0.002)


def test_running_mean() -> None:
    values = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_allclose(centred_mean(values, 3), [1.5, 2.0, 3.0, 4.0, 4.5])


def test_inertial_number_formula() -> None:
    # I = eps_dot d sqrt(rho / p): 1/s * 5 mm * sqrt(2650 / 1e6)
    assert inertial_number(1.0, 0.005, 2650.0, 1e6) == pytest.approx(0.005 * math.sqrt(2.65e-3))


def test_settings_refuse_unknown_names_and_bad_values() -> None:
    with pytest.raises(ConfigError, match="unknown triaxial settings"):
        TriaxialSettings.from_mapping({"particle_cnt": 300})
    with pytest.raises(ConfigError, match="porosity"):
        TriaxialSettings(porosity=1.2)
    with pytest.raises(ConfigError, match="servo_gain_factor"):
        TriaxialSettings(servo_gain_factor=1.5)
    with pytest.raises(ConfigError, match="modulus_range"):
        TriaxialSettings(modulus_range=(0.6, 0.2))
    with pytest.raises(ConfigError, match="size distribution"):
        TriaxialSettings(size_distribution={"kind": "lognormal"})
    settings = TriaxialSettings.from_mapping({"modulus_range": [0.2, 0.6], "particle_count": 300})
    assert settings.modulus_range == (0.2, 0.6)
    assert TriaxialSettings.from_mapping(settings.to_dict()) == settings


def test_strain_rate_follows_the_inertial_number() -> None:
    settings = TriaxialSettings(inertial_number=2e-4)
    rate = settings.strain_rate(2e6, 0.005)
    assert inertial_number(rate, 0.005, settings.particle_density_kg_per_m3, 2e6) == pytest.approx(
        2e-4
    )
    assert TriaxialSettings(strain_rate_per_s=0.3).strain_rate(2e6, 0.005) == 0.3


def test_quasi_static_check_raises_or_warns() -> None:
    # I = 1/s * 5 mm * sqrt(2650 / 1e6) = 2.6e-4 > 1e-4
    strict = TriaxialSettings(strain_rate_per_s=1.0, inertial_number_limit=1e-4)
    with pytest.raises(QuasiStaticError, match="inertial_number"):
        check_requested_rate(strict, 1e6, 0.005, 2650.0)
    lenient = TriaxialSettings(strain_rate_per_s=1.0, inertial_number_limit=1e-4, on_dynamic="warn")
    with pytest.warns(QuasiStaticWarning, match="quasi-static"):
        assert check_requested_rate(lenient, 1e6, 0.005, 2650.0) == 1.0
    assert check_requested_rate(TriaxialSettings(), 1e6, 0.005, 2650.0) > 0


def test_record_interval_follows_the_elastic_strain_scale() -> None:
    settings = TriaxialSettings()
    assert settings.record_interval(1e6, 28.3e9) == pytest.approx(0.1 * 1e6 / 28.3e9)
    assert settings.record_interval(3e6, 1e8) == settings.record_strain_interval
