"""Is bucket design B better than design A? Means, confidence intervals and t-tests over seeds.

Each design is run on the same formation with several random seeds (or formation beds); one
metric (payload, fill factor, drag force) gives one value per run. :func:`summarize` gives a
sample's mean and Student-t confidence interval, :func:`compare` the difference of the means
(B - A) with its interval and a t-test: Welch's (unequal variances) for independent runs, or the
paired test when run ``i`` of A and of B share seed and bed ``i`` (then the seed-to-seed
scatter cancels and smaller differences are resolved). :func:`comparison_table` writes the
report's Markdown table.

The interval of a comparison is at ``1 - alpha``, so it excludes zero exactly when the test is
significant. Samples without scatter (identical runs) are handled without NaN: equal means give
``p = 1``, different means ``p = 0``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from dragline_sim.errors import ConfigError

__all__ = [
    "Comparison",
    "Summary",
    "compare",
    "comparison_table",
    "comparison_table_header",
    "format_comparison",
    "summarize",
    "welch_df",
]

WELCH = "Welch's t-test"
PAIRED = "paired t-test"


@dataclass(frozen=True)
class Summary:
    """A sample of one metric over seeds.

    Attributes:
        n: number of values (runs).
        mean: sample mean, in the metric's unit.
        std: sample standard deviation (ddof = 1).
        ci_low, ci_high: Student-t confidence interval of the mean at ``confidence``.
        confidence: level of the interval, e.g. 0.95.
    """

    n: int
    mean: float
    std: float
    ci_low: float
    ci_high: float
    confidence: float = 0.95


@dataclass(frozen=True)
class Comparison:
    """Design B against design A on one metric.

    Attributes:
        summary_a, summary_b: the two samples (intervals at ``confidence``).
        difference: ``summary_b.mean - summary_a.mean`` (for paired samples the same number, the
            mean of the differences).
        ci_low, ci_high: confidence interval of the difference at ``confidence``.
        statistic: the t statistic (``±inf`` for different samples without scatter).
        df: degrees of freedom (Welch-Satterthwaite, or ``n - 1`` paired).
        p_value: two-sided p-value.
        alpha: significance level; ``confidence = 1 - alpha``.
        significant: ``p_value < alpha``.
        test: :data:`WELCH` or :data:`PAIRED`.
    """

    summary_a: Summary
    summary_b: Summary
    difference: float
    ci_low: float
    ci_high: float
    statistic: float
    df: float
    p_value: float
    alpha: float
    significant: bool
    test: str

    @property
    def confidence(self) -> float:
        """Level of the intervals, ``1 - alpha``."""
        return 1.0 - self.alpha


def _sample(values: Iterable[float], name: str = "values") -> np.ndarray:
    """``values`` as a 1-D float array of at least two finite numbers."""
    try:
        array = np.asarray(list(values), dtype=float)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{name} must be numbers, one per seed: {err}") from err
    if array.ndim != 1:
        raise ConfigError(f"{name} must be a flat list of numbers, one per seed")
    if array.size < 2:
        raise ConfigError(
            f"{name}: at least 2 seeds are needed for a spread and a confidence interval, got "
            f"{array.size}; run the design with more seeds"
        )
    if not np.all(np.isfinite(array)):
        raise ConfigError(
            f"{name} holds NaN or infinite values (a failed run?); drop or rerun those seeds"
        )
    return array


def _check_level(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ConfigError(f"a confidence level is in (0, 1), e.g. 0.95; got {confidence}")


def _summary(x: np.ndarray, confidence: float) -> Summary:
    n = int(x.size)
    mean = float(np.mean(x))
    std = 0.0 if np.ptp(x) == 0 else float(np.std(x, ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1)) * std / math.sqrt(n)
    return Summary(n, mean, std, mean - half, mean + half, confidence)


def summarize(values: Iterable[float], confidence: float = 0.95) -> Summary:
    """Mean, sample standard deviation and Student-t interval of the mean of ``values``.

    The interval is ``mean ± t_{(1+confidence)/2, n-1} · std / sqrt(n)``.

    Raises:
        ConfigError: fewer than 2 values, a non-finite value, or a level outside (0, 1).
    """
    _check_level(confidence)
    return _summary(_sample(values), confidence)


def _t_test(difference: float, se: float, df: float, confidence: float) -> tuple[float, ...]:
    """t statistic, two-sided p-value and interval of ``difference`` with standard error ``se``.

    Zero ``se`` (no scatter) makes the difference exact: ``p = 1`` when it is zero, else 0.
    """
    if se == 0.0:
        if difference == 0.0:
            return 0.0, 1.0, difference, difference
        return math.copysign(math.inf, difference), 0.0, difference, difference
    statistic = difference / se
    p_value = float(2.0 * stats.t.sf(abs(statistic), df))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, df)) * se
    return statistic, p_value, difference - half, difference + half


def welch_df(var_a: float, n_a: int, var_b: float, n_b: int) -> float:
    """Welch-Satterthwaite degrees of freedom of a difference of two means.

    ``(va/na + vb/nb)^2 / ((va/na)^2/(na-1) + (vb/nb)^2/(nb-1))``; ``na + nb - 2`` when both
    variances are zero (the formula is then 0/0).
    """
    wa, wb = var_a / n_a, var_b / n_b
    if wa == 0.0 and wb == 0.0:
        return float(n_a + n_b - 2)
    return (wa + wb) ** 2 / (wa**2 / (n_a - 1) + wb**2 / (n_b - 1))


def compare(
    a: Sequence[float], b: Sequence[float], alpha: float = 0.05, paired: bool = False
) -> Comparison:
    """Compare design B with design A on one metric: difference B - A, its interval, t-test.

    Welch's test (``scipy.stats.ttest_ind(b, a, equal_var=False)``) or the paired test
    (``scipy.stats.ttest_rel(b, a)``), written out with the Student-t distribution so that
    samples without scatter give exact answers instead of scipy's precision-loss warnings.

    Args:
        a, b: the metric's values over seeds, one per run.
        alpha: significance level; the intervals are at ``1 - alpha``.
        paired: ``True`` when ``a[i]`` and ``b[i]`` come from the same seed and formation bed;
            then the paired t-test on ``b - a`` is used, else Welch's unequal-variance test.

    Raises:
        ConfigError: fewer than 2 values in a sample, non-finite values, samples of unequal
            length when paired, or ``alpha`` outside (0, 1).
    """
    if not 0.0 < alpha < 1.0:
        raise ConfigError(f"alpha is a significance level in (0, 1), e.g. 0.05; got {alpha}")
    xa, xb = _sample(a, "a"), _sample(b, "b")
    confidence = 1.0 - alpha
    summary_a, summary_b = _summary(xa, confidence), _summary(xb, confidence)
    if paired:
        if xa.size != xb.size:
            raise ConfigError(
                f"paired samples need one value of each design per seed; got {xa.size} values "
                f"for a and {xb.size} for b. Use paired=False for independent runs."
            )
        d = _summary(xb - xa, confidence)
        difference, se, df, test = d.mean, d.std / math.sqrt(d.n), float(d.n - 1), PAIRED
    else:
        difference = summary_b.mean - summary_a.mean
        va, vb = summary_a.std**2, summary_b.std**2
        se = math.sqrt(va / summary_a.n + vb / summary_b.n)
        df, test = welch_df(va, summary_a.n, vb, summary_b.n), WELCH
    statistic, p_value, ci_low, ci_high = _t_test(difference, se, df, confidence)
    return Comparison(
        summary_a=summary_a,
        summary_b=summary_b,
        difference=difference,
        ci_low=ci_low,
        ci_high=ci_high,
        statistic=statistic,
        df=df,
        p_value=p_value,
        alpha=alpha,
        significant=p_value < alpha,
        test=test,
    )


def _num(x: float, signed: bool = False) -> str:
    """Four significant digits, no ``-0``."""
    x = 0.0 if x == 0 else x
    return f"{x:+.4g}" if signed else f"{x:.4g}"


def _p(p: float) -> str:
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def comparison_table_header(label_a: str = "A", label_b: str = "B") -> str:
    """The two header lines of the table :func:`format_comparison` writes rows of."""
    a, b = _cell(label_a), _cell(label_b)
    columns = [
        "Metric",
        f"{a}: mean ± s.d. (n)",
        f"{b}: mean ± s.d. (n)",
        f"{b} − {a} [CI]",
        "p (test)",
        "Significant",
    ]
    return "| " + " | ".join(columns) + " |\n" + "|---" * len(columns) + "|"


def format_comparison(metric_name: str, unit: str, comparison: Comparison) -> str:
    """One Markdown table row for the report (header: :func:`comparison_table_header`).

    Example: ``| payload (t) | 12.3 ± 0.4 (5) | 13.1 ± 0.35 (5) | +0.8 [95 % CI +0.25, +1.35]
    | 0.012 (Welch's t-test) | yes |``.
    """
    c = comparison
    metric = f"{metric_name} ({unit})" if unit else metric_name
    level = f"{100 * c.confidence:.4g} % CI"
    cells = [
        metric,
        f"{_num(c.summary_a.mean)} ± {_num(c.summary_a.std)} ({c.summary_a.n})",
        f"{_num(c.summary_b.mean)} ± {_num(c.summary_b.std)} ({c.summary_b.n})",
        f"{_num(c.difference, True)} [{level} {_num(c.ci_low, True)}, {_num(c.ci_high, True)}]",
        f"{_p(c.p_value)} ({c.test})",
        "yes" if c.significant else "no",
    ]
    return "| " + " | ".join(_cell(cell) for cell in cells) + " |"


def comparison_table(
    rows: Iterable[tuple[str, str, Comparison]], label_a: str = "A", label_b: str = "B"
) -> str:
    """A Markdown table of ``(metric_name, unit, comparison)`` rows, with its header."""
    lines = [comparison_table_header(label_a, label_b)]
    lines += [format_comparison(name, unit, comparison) for name, unit, comparison in rows]
    return "\n".join(lines)
