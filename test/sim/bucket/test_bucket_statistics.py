"""Bucket comparison statistics, against hand-computed values and a scipy-free t distribution."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import stats

from dragline_sim.bucket.statistics import (
    PAIRED,
    WELCH,
    compare,
    comparison_table,
    format_comparison,
    summarize,
    welch_df,
)
from dragline_sim.errors import ConfigError

# --- an independent Student t distribution: the density integrated by Simpson's rule (math only)


def _t_pdf(x: float, nu: float) -> float:
    c = math.gamma((nu + 1) / 2) / (math.sqrt(nu * math.pi) * math.gamma(nu / 2))
    return c * (1 + x * x / nu) ** (-(nu + 1) / 2)


def _t_mass(t: float, nu: float, intervals: int = 4000) -> float:
    """P(0 < T < t) for t >= 0, by Simpson's rule."""
    h = t / intervals
    inner = sum((4 if i % 2 else 2) * _t_pdf(i * h, nu) for i in range(1, intervals))
    return h / 3 * (_t_pdf(0.0, nu) + inner + _t_pdf(t, nu))


def _two_sided_p(t: float, nu: float) -> float:
    return 1 - 2 * _t_mass(abs(t), nu)


def _t_quantile_975(nu: float) -> float:
    lo, hi = 0.0, 20.0
    for _ in range(60):  # bisection on P(0 < T < t) = 0.475
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _t_mass(mid, nu) < 0.475 else (lo, mid)
    return (lo + hi) / 2


def test_the_reference_t_distribution_matches_the_table():
    assert _t_quantile_975(4) == pytest.approx(2.776445, abs=1e-6)  # t_{0.975, 4}
    assert _t_quantile_975(10) == pytest.approx(2.228139, abs=1e-6)


# --- summarize


def test_summary_ci_matches_the_textbook_example():
    s = summarize([10.0, 12.0, 14.0, 16.0, 18.0])

    # mean 14, s^2 = (16 + 4 + 0 + 4 + 16) / 4 = 10, s / sqrt(5) = sqrt(2), t_{0.975,4} = 2.776445
    half = 2.776445 * math.sqrt(2.0)
    assert (s.n, s.mean, s.std) == (5, 14.0, pytest.approx(math.sqrt(10.0)))
    assert s.ci_low == pytest.approx(14.0 - half, abs=1e-5)  # 10.07355
    assert s.ci_high == pytest.approx(14.0 + half, abs=1e-5)  # 17.92645
    assert s.confidence == 0.95


def test_summary_of_identical_values_has_a_zero_width_interval():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s = summarize([0.1, 0.1, 0.1])
    assert (s.std, s.ci_low, s.ci_high) == (0.0, s.mean, s.mean)


@pytest.mark.parametrize(
    ("values", "match"),
    [([], "at least 2 seeds"), ([3.0], "at least 2 seeds"), ([1.0, math.nan], "NaN")],
)
def test_summary_refuses_too_few_or_non_finite_values(values, match):
    with pytest.raises(ConfigError, match=match):
        summarize(values)


# --- compare


def test_welch_matches_the_hand_computed_example():
    a = [1.0, 2.0, 3.0, 4.0, 5.0]  # mean 3, s^2 = 2.5
    b = [2.0, 4.0, 6.0, 8.0, 10.0]  # mean 6, s^2 = 10
    se = math.sqrt(2.5 / 5 + 10.0 / 5)  # sqrt(2.5)
    t = 3.0 / se  # 1.897367
    df = (0.5 + 2.0) ** 2 / (0.5**2 / 4 + 2.0**2 / 4)  # Welch-Satterthwaite: 100 / 17
    p = _two_sided_p(t, df)
    half = _t_quantile_975(df) * se

    c = compare(a, b)

    assert c.test == WELCH
    assert c.difference == 3.0
    assert c.df == pytest.approx(100 / 17) == welch_df(2.5, 5, 10.0, 5)
    assert c.statistic == pytest.approx(1.897367, abs=1e-6) == t
    assert p == pytest.approx(0.107531, abs=1e-5)
    assert c.p_value == pytest.approx(p, abs=1e-8)
    assert (c.ci_low, c.ci_high) == (
        pytest.approx(3 - half, abs=1e-6),
        pytest.approx(3 + half, abs=1e-6),
    )
    assert not c.significant


def test_paired_test_matches_the_hand_computed_example_and_sees_a_small_shift():
    a = [10.0, 12.0, 9.0, 11.0, 13.0]  # seed-to-seed scatter s = 1.58
    b = [x + d for x, d in zip(a, [0.5, 0.7, 0.4, 0.6, 0.5], strict=True)]
    # d: mean 0.54, s^2 = (0.0016 + 0.0256 + 0.0196 + 0.0036 + 0.0016) / 4 = 0.013
    se = math.sqrt(0.013 / 5)
    t = 0.54 / se  # 10.590
    half = 2.776445 * se  # 0.14157

    paired = compare(a, b, paired=True)

    assert paired.test == PAIRED and paired.df == 4
    assert paired.difference == pytest.approx(0.54)
    assert paired.statistic == pytest.approx(t)
    assert paired.p_value == pytest.approx(_two_sided_p(t, 4), rel=1e-6)
    assert paired.p_value == pytest.approx(4.5e-4, rel=0.05)
    assert (paired.ci_low, paired.ci_high) == (
        pytest.approx(0.54 - half, abs=1e-5),
        pytest.approx(0.54 + half, abs=1e-5),
    )
    assert paired.significant
    assert not compare(a, b).significant  # the same runs taken as independent: scatter hides it


def test_identical_samples_are_not_significant_and_warn_nothing():
    a = [4.1, 3.9, 4.3, 4.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        results = [
            compare(a, a),
            compare(a, a, paired=True),  # all differences 0: no scatter
            compare([3.2] * 4, [3.2] * 4),
            compare([3.2] * 4, [3.2] * 4, paired=True),
        ]
    for c in results:
        assert (c.difference, c.p_value, c.significant) == (0.0, 1.0, False)
        assert (c.ci_low, c.ci_high) == (0.0, 0.0) or c.ci_low < 0 < c.ci_high
        assert not any(math.isnan(x) for x in (c.statistic, c.df, c.ci_low, c.ci_high))


def test_clearly_different_samples_are_significant():
    a = [10.0, 10.5, 9.8, 10.2, 10.1]
    b = [12.0, 12.3, 11.9, 12.2, 12.1]

    c = compare(a, b)

    assert c.significant and c.p_value < 1e-5
    assert 0 < c.ci_low < c.difference < c.ci_high
    exact = compare([1.0, 1.0, 1.0], [2.0, 2.0, 2.0])  # no scatter at all
    assert (exact.p_value, exact.statistic, exact.significant) == (0.0, math.inf, True)
    one_constant = compare([1.0, 1.0, 1.0], [1.0, 2.0, 3.0])  # no precision-loss warning
    assert one_constant.df == pytest.approx(2.0)


def test_compare_agrees_with_scipy_and_its_interval_with_its_test():
    rng = np.random.default_rng(7)
    for _ in range(20):
        a = rng.normal(10.0, 1.0, size=6)
        b = a + rng.normal(0.8, 1.0, size=6)
        for paired, reference in [
            (False, stats.ttest_ind(b, a, equal_var=False)),
            (True, stats.ttest_rel(b, a)),
        ]:
            c = compare(a, b, alpha=0.1, paired=paired)
            ci = reference.confidence_interval(0.9)
            assert c.p_value == pytest.approx(reference.pvalue, rel=1e-9)
            assert (c.ci_low, c.ci_high) == (pytest.approx(ci.low), pytest.approx(ci.high))
            assert c.significant == (not c.ci_low <= 0 <= c.ci_high)


@pytest.mark.parametrize(
    ("a", "b", "kwargs", "match"),
    [
        ([1.0], [1.0, 2.0], {}, "at least 2 seeds"),
        ([1.0, 2.0, 3.0], [1.0, 2.0], {"paired": True}, "one value of each design per seed"),
        ([1.0, 2.0], [1.0, 2.0], {"alpha": 1.0}, "alpha"),
        ([1.0, 2.0], [1.0, math.inf], {}, "NaN or infinite"),
    ],
)
def test_compare_refuses_bad_input(a, b, kwargs, match):
    with pytest.raises(ConfigError, match=match):
        compare(a, b, **kwargs)


# --- the report


def test_format_comparison_writes_one_markdown_row():
    c = compare([1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 4.0, 6.0, 8.0, 10.0])

    row = format_comparison("payload", "t", c)

    assert row == (
        "| payload (t) | 3 ± 1.581 (5) | 6 ± 3.162 (5) | +3 [95 % CI -0.8877, +6.888] "
        "| 0.108 (Welch's t-test) | no |"
    )
    assert format_comparison("a|b", "", c).startswith("| a\\|b | ")


def test_comparison_table_has_a_header_and_a_row_per_metric():
    c = compare([10.0, 10.5, 9.8], [12.0, 12.3, 11.9], paired=True)

    table = comparison_table([("payload", "t", c), ("drag force", "kN", c)], "standard", "new")

    lines = table.splitlines()
    assert len(lines) == 4
    assert lines[0].startswith("| Metric | standard: mean ± s.d. (n) | new: mean ± s.d. (n) |")
    assert lines[1] == "|---|---|---|---|---|---|"
    assert all(line.count("|") == 7 for line in lines)
    assert "(paired t-test) | yes |" in lines[3]
