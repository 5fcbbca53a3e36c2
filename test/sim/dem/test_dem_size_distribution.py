"""Size distributions against their analytic laws (scipy quadrature, gamma functions, KS)."""

import math

import numpy as np
import pytest
from scipy import integrate, special, stats

from dragline_sim.dem.size_distribution import (
    DiscreteFractions,
    RosinRammler,
    UniformRadius,
    from_config,
    particle_count_for_volume,
)
from dragline_sim.errors import ConfigError


def _mass_weighted_ks(diameters: np.ndarray, mass_cdf) -> tuple[float, float]:
    """(sup |F_mass - P|, effective sample size) of a sample weighted by x**3."""
    order = np.argsort(diameters)
    x = diameters[order]
    w = x**3
    upper = np.cumsum(w) / w.sum()
    lower = upper - w / w.sum()
    p = mass_cdf(x)
    distance = max(np.max(np.abs(upper - p)), np.max(np.abs(lower - p)))
    return float(distance), float(w.sum() ** 2 / np.sum(w**2))


# ----------------------------------------------------------------------------- uniform


def test_uniform_samples_follow_uniform_law() -> None:
    dist = UniformRadius(0.01, 0.03)
    radii = dist.sample(50_000, np.random.default_rng(1))
    assert radii.shape == (50_000,)
    assert radii.min() >= 0.01 and radii.max() <= 0.03
    assert stats.kstest(radii, stats.uniform(0.01, 0.02).cdf).pvalue > 1e-3


def test_uniform_mean_volume_matches_quadrature() -> None:
    dist = UniformRadius(0.01, 0.03)
    expected = integrate.quad(lambda r: 4 / 3 * math.pi * r**3 / 0.02, 0.01, 0.03)[0]
    assert dist.mean_volume_m3() == pytest.approx(expected, rel=1e-12)
    assert UniformRadius(0.02, 0.02).mean_volume_m3() == pytest.approx(4 / 3 * math.pi * 8e-6)


@pytest.mark.parametrize(("lo", "hi"), [(0.03, 0.01), (-0.01, 0.02), (0.0, 0.01), (0.01, np.inf)])
def test_uniform_rejects_bad_bounds(lo: float, hi: float) -> None:
    with pytest.raises(ConfigError):
        UniformRadius(lo, hi)


def test_sample_count_must_be_non_negative_integer() -> None:
    with pytest.raises(ConfigError, match="non-negative integer"):
        UniformRadius(0.01, 0.02).sample(-1, np.random.default_rng(0))
    assert UniformRadius(0.01, 0.02).sample(0, np.random.default_rng(0)).shape == (0,)


# ---------------------------------------------------------------------------- discrete


def test_discrete_recovers_mass_fractions() -> None:
    radii, fractions = (0.001, 0.002, 0.004), (0.2, 0.3, 0.5)
    dist = DiscreteFractions(radii, fractions)
    sample = dist.sample(1_000_000, np.random.default_rng(2))
    mass = np.array([np.sum(sample[sample == r] ** 3) for r in radii])
    np.testing.assert_allclose(mass / mass.sum(), fractions, atol=0.01)


def test_discrete_number_fractions_and_mean_volume_by_hand() -> None:
    dist = DiscreteFractions((1.0, 2.0), (0.5, 0.5))
    # number ∝ w / r^3: 0.5 and 0.0625 -> 8/9 and 1/9
    np.testing.assert_allclose(dist.number_fractions(), [8 / 9, 1 / 9])
    assert dist.mean_volume_m3() == pytest.approx(4 / 3 * math.pi * (8 / 9 + 8 / 9))
    assert (dist.min_radius_m, dist.max_radius_m) == (1.0, 2.0)


@pytest.mark.parametrize(
    ("radii", "fractions", "match"),
    [
        ((0.01, 0.02), (0.5, 0.4), "sum to"),
        ((0.01, 0.02), (0.5,), "one mass fraction per radius"),
        ((0.01, -0.02), (0.5, 0.5), "radii_m\\[1\\]"),
        ((0.01, 0.02), (1.2, -0.2), "mass_fractions\\[1\\]"),
        ((), (), "at least one"),
    ],
)
def test_discrete_validation(radii: tuple, fractions: tuple, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        DiscreteFractions(radii, fractions)


def test_discrete_accepts_sum_within_tolerance() -> None:
    DiscreteFractions((0.01, 0.02), (0.5, 0.5 + 5e-7))


# ------------------------------------------------------------------------ rosin-rammler


def test_rosin_rammler_mass_cdf_matches_law() -> None:
    dist = RosinRammler(characteristic_size_m=0.05, uniformity_index=2.0, d_min_m=0.02, d_max_m=0.1)
    diameters = 2.0 * dist.sample(200_000, np.random.default_rng(3))
    assert diameters.min() >= 0.02 and diameters.max() <= 0.1

    def law(x: np.ndarray) -> np.ndarray:  # written out independently of the class
        p = 1.0 - np.exp(-((x / 0.05) ** 2.0))
        lo, hi = 1.0 - math.exp(-(0.4**2)), 1.0 - math.exp(-(2.0**2))
        return (p - lo) / (hi - lo)

    distance, n_eff = _mass_weighted_ks(diameters, law)
    tolerance = 2.0 / math.sqrt(n_eff)
    assert distance < tolerance
    # Negative control: drawing diameters straight from P (by number) misses the mass law.
    u = np.random.default_rng(4).random(200_000)
    lo, hi = law(np.array([0.02]))[0], law(np.array([0.1]))[0]
    p_lo, p_hi = 1 - math.exp(-(0.4**2)), 1 - math.exp(-(2.0**2))
    naive = 0.05 * (-np.log(1 - (p_lo + u * (p_hi - p_lo)))) ** 0.5
    assert (lo, hi) == (0.0, 1.0)
    assert _mass_weighted_ks(naive, law)[0] > 10 * tolerance


def test_rosin_rammler_number_cdf_matches_incomplete_gamma() -> None:
    # Number density ∝ x^(n-4) exp(-(x/xc)^n); with u = (x/xc)^n it is the gamma law of
    # shape a = 1 - 3/n, so the number CDF is a difference of regularised gamma functions.
    xc, n, d_min, d_max = 0.05, 4.5, 0.01, 0.09
    dist = RosinRammler(xc, n, d_min, d_max)
    a = 1.0 - 3.0 / n

    def number_cdf(x: np.ndarray) -> np.ndarray:
        g = special.gammainc(a, (np.asarray(x) / xc) ** n)
        g_lo, g_hi = special.gammainc(a, (d_min / xc) ** n), special.gammainc(a, (d_max / xc) ** n)
        return (g - g_lo) / (g_hi - g_lo)

    diameters = 2.0 * dist.sample(100_000, np.random.default_rng(5))
    assert stats.kstest(diameters, number_cdf).pvalue > 1e-3


def test_rosin_rammler_mean_volume_matches_quadrature() -> None:
    xc, n, d_min, d_max = 0.05, 1.5, 0.01, 0.2
    dist = RosinRammler(xc, n, d_min, d_max)

    def number_density(x: float) -> float:
        return x ** (n - 4.0) * math.exp(-((x / xc) ** n))

    z = integrate.quad(number_density, d_min, d_max, limit=200)[0]
    m3 = integrate.quad(lambda x: x**3 * number_density(x), d_min, d_max, limit=200)[0]
    assert dist.mean_volume_m3() == pytest.approx(math.pi / 6 * m3 / z, rel=1e-6)
    radii = dist.sample(400_000, np.random.default_rng(6))
    assert np.mean(4 / 3 * math.pi * radii**3) == pytest.approx(dist.mean_volume_m3(), rel=0.02)


def test_rosin_rammler_far_tail_stays_finite() -> None:
    # All of the (truncated) mass sits far above xc: P(x) rounds to 1, the ratio must not.
    dist = RosinRammler(0.001, 3.0, 0.01, 0.02)
    cdf = dist.mass_cdf(np.array([0.01, 0.0100001, 0.02]))
    assert np.all(np.isfinite(cdf)) and cdf[0] == 0.0 and cdf[-1] == pytest.approx(1.0)
    radii = dist.sample(1000, np.random.default_rng(8))
    assert np.all((radii >= 0.005) & (radii <= 0.01))


def test_rosin_rammler_is_deterministic_for_a_seed() -> None:
    dist = RosinRammler(0.05, 2.0, 0.02, 0.1)
    a = dist.sample(100, np.random.default_rng(7))
    b = dist.sample(100, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((0.05, 2.0, 0.1, 0.02), "below d_max_m"),
        ((0.05, -1.0, 0.01, 0.1), "uniformity_index"),
        ((-0.05, 2.0, 0.01, 0.1), "characteristic_size_m"),
        ((1e-6, 100.0, 1.0, 2.0), "overflows"),
    ],
)
def test_rosin_rammler_validation(args: tuple, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        RosinRammler(*args)


# -------------------------------------------------------------------------- factories


def test_from_config_builds_each_kind() -> None:
    assert from_config({"kind": "uniform", "r_min_m": 0.01, "r_max_m": 0.02}) == UniformRadius(
        0.01, 0.02
    )
    discrete = from_config(
        {"kind": "discrete", "radii_m": [0.01, 0.02], "mass_fractions": [0.25, 0.75]}
    )
    assert discrete == DiscreteFractions((0.01, 0.02), (0.25, 0.75))
    rr = from_config(
        {
            "kind": "rosin_rammler",
            "characteristic_size_m": 0.05,
            "uniformity_index": 2,
            "d_min_m": 0.02,
            "d_max_m": 0.1,
        }
    )
    assert rr == RosinRammler(0.05, 2.0, 0.02, 0.1)


def test_from_config_unknown_kind_lists_valid_kinds() -> None:
    with pytest.raises(ConfigError, match="discrete, rosin_rammler, uniform"):
        from_config({"kind": "gaussian"})


def test_from_config_reports_missing_and_unexpected_fields() -> None:
    with pytest.raises(ConfigError, match="missing: \\['r_max_m'\\].*unexpected: \\['r_mx_m'\\]"):
        from_config({"kind": "uniform", "r_min_m": 0.01, "r_mx_m": 0.02})
    with pytest.raises(ConfigError, match="bad value"):
        from_config({"kind": "uniform", "r_min_m": "small", "r_max_m": 0.02})


def test_particle_count_for_volume() -> None:
    dist = UniformRadius(0.01, 0.01)
    expected = round(1.0 * 0.6 / (4 / 3 * math.pi * 1e-6))
    assert particle_count_for_volume(dist, 1.0, 0.6) == expected
    with pytest.raises(ConfigError):
        particle_count_for_volume(dist, 1.0, 1.5)
