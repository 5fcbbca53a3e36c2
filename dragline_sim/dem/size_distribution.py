"""Particle size distributions: seeded sampling of sphere radii.

Three distributions, each a frozen dataclass validated on construction (``ConfigError``):

- :class:`UniformRadius`: radius uniform *by number* in ``[r_min_m, r_max_m]``.
- :class:`DiscreteFractions`: a few radii with *mass* fractions, as sieve data give them.
- :class:`RosinRammler`: the Rosin-Rammler (Weibull) law for *diameters*, by *mass*.

All sizes are SI (m). ``sample(n, rng)`` returns ``n`` radii, m, shape ``(n,)``, drawn from the
*number* distribution: a bed filled with these particles has the requested *mass* distribution.
Mass fractions convert to number fractions as ``p_i ∝ w_i / r_i**3`` (equal densities).

:func:`from_config` builds one from a plain ``dict`` (scenario files).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol

import numpy as np

from dragline_sim.errors import ConfigError

__all__ = [
    "DiscreteFractions",
    "RadiusDistribution",
    "RosinRammler",
    "UniformRadius",
    "from_config",
    "particle_count_for_volume",
]

_SPHERE = 4.0 * math.pi / 3.0
_FRACTION_TOLERANCE = 1e-6
_RR_GRID_POINTS = 16385


class RadiusDistribution(Protocol):
    """What the rest of the engine needs from a size distribution."""

    @property
    def min_radius_m(self) -> float: ...

    @property
    def max_radius_m(self) -> float: ...

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray: ...

    def mean_volume_m3(self) -> float: ...


def _check_count(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise ConfigError(f"sample count must be a non-negative integer, got {n!r}")
    return int(n)


def _check_positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ConfigError(f"{name} must be a positive finite number, got {value!r}")
    return value


@dataclass(frozen=True)
class UniformRadius:
    """Radius uniform by number in ``[r_min_m, r_max_m]``, m (equal bounds: monodisperse)."""

    r_min_m: float
    r_max_m: float

    def __post_init__(self) -> None:
        _check_positive("r_min_m", self.r_min_m)
        _check_positive("r_max_m", self.r_max_m)
        if self.r_min_m > self.r_max_m:
            raise ConfigError(
                f"r_min_m ({self.r_min_m}) exceeds r_max_m ({self.r_max_m}); swap them"
            )

    @property
    def min_radius_m(self) -> float:
        return float(self.r_min_m)

    @property
    def max_radius_m(self) -> float:
        return float(self.r_max_m)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` radii, m, shape ``(n,)``."""
        return rng.uniform(self.r_min_m, self.r_max_m, size=_check_count(n))

    def mean_volume_m3(self) -> float:
        """Mean particle volume by number, m^3: ``4/3 pi E[r^3]``."""
        a, b = float(self.r_min_m), float(self.r_max_m)
        if b == a:
            return _SPHERE * a**3
        return _SPHERE * (b**4 - a**4) / (4.0 * (b - a))


@dataclass(frozen=True)
class DiscreteFractions:
    """Discrete radii (m) with mass fractions that sum to 1 (sieve data, equal densities)."""

    radii_m: tuple[float, ...]
    mass_fractions: tuple[float, ...]

    def __post_init__(self) -> None:
        radii = tuple(float(r) for r in self.radii_m)
        fractions = tuple(float(w) for w in self.mass_fractions)
        object.__setattr__(self, "radii_m", radii)
        object.__setattr__(self, "mass_fractions", fractions)
        if not radii:
            raise ConfigError("DiscreteFractions needs at least one radius")
        if len(radii) != len(fractions):
            raise ConfigError(
                f"radii_m has {len(radii)} entries but mass_fractions has {len(fractions)}; "
                "give one mass fraction per radius"
            )
        for i, r in enumerate(radii):
            _check_positive(f"radii_m[{i}]", r)
        for i, w in enumerate(fractions):
            if not math.isfinite(w) or w < 0.0:
                raise ConfigError(f"mass_fractions[{i}] must be >= 0, got {w!r}")
        total = math.fsum(fractions)
        if abs(total - 1.0) > _FRACTION_TOLERANCE:
            raise ConfigError(
                f"mass_fractions sum to {total!r}, not 1 (tolerance {_FRACTION_TOLERANCE}); "
                "normalise them (divide each by their sum)"
            )

    @property
    def min_radius_m(self) -> float:
        return min(r for r, w in zip(self.radii_m, self.mass_fractions, strict=True) if w > 0)

    @property
    def max_radius_m(self) -> float:
        return max(r for r, w in zip(self.radii_m, self.mass_fractions, strict=True) if w > 0)

    def number_fractions(self) -> np.ndarray:
        """Number fraction of each radius, shape ``(K,)``, sums to 1: ``p_i ∝ w_i / r_i**3``."""
        radii = np.asarray(self.radii_m)
        weights = np.asarray(self.mass_fractions) / radii**3
        return weights / weights.sum()

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` radii, m, shape ``(n,)``, by number fraction."""
        return rng.choice(np.asarray(self.radii_m), size=_check_count(n), p=self.number_fractions())

    def mean_volume_m3(self) -> float:
        """Mean particle volume by number, m^3: ``sum_i p_i 4/3 pi r_i**3``."""
        radii = np.asarray(self.radii_m)
        return float(np.sum(self.number_fractions() * _SPHERE * radii**3))


@dataclass(frozen=True)
class RosinRammler:
    """Rosin-Rammler law for particle *diameters* x, by *mass*, truncated to ``[d_min_m, d_max_m]``.

    The mass fraction finer than x is ``P(x) = 1 - exp(-(x / xc)**n)`` with ``xc`` =
    ``characteristic_size_m`` (the size with 63.2 % of the mass finer; ``x50 = xc ln(2)**(1/n)``)
    and ``n`` = ``uniformity_index``. Truncation renormalises P between ``d_min_m`` and
    ``d_max_m``. The number density follows ``f_N(x) ∝ P'(x) / x**3``; it is sampled by inverting
    its cumulative integral, tabulated on a fine grid in ``ln x`` (relative error far below any
    sample's resolution).
    """

    characteristic_size_m: float
    uniformity_index: float
    d_min_m: float
    d_max_m: float

    def __post_init__(self) -> None:
        _check_positive("characteristic_size_m", self.characteristic_size_m)
        _check_positive("uniformity_index", self.uniformity_index)
        _check_positive("d_min_m", self.d_min_m)
        _check_positive("d_max_m", self.d_max_m)
        if self.d_min_m >= self.d_max_m:
            raise ConfigError(
                f"d_min_m ({self.d_min_m}) must be below d_max_m ({self.d_max_m}); "
                "for one size use UniformRadius with r_min_m == r_max_m"
            )
        if not np.all(np.isfinite(self._table[1])):
            raise ConfigError(
                "the Rosin-Rammler law overflows between d_min_m and d_max_m (sizes far above "
                "characteristic_size_m); move the truncation sizes towards characteristic_size_m"
            )

    @cached_property
    def _table(self) -> tuple[np.ndarray, np.ndarray, float]:
        """(ln x grid (M,), number CDF on it (M,), mean x**3 by number, m^3)."""
        s = np.linspace(math.log(self.d_min_m), math.log(self.d_max_m), _RR_GRID_POINTS)
        n = float(self.uniformity_index)
        with np.errstate(over="ignore", invalid="ignore"):  # overflow -> NaN, caught by caller
            u = np.exp(n * (s - math.log(self.characteristic_size_m)))
            # Number density in s = ln x: x**(n-3) exp(-u), scaled by its maximum on the grid.
            log_g = (n - 3.0) * s - u
            g = np.exp(log_g - log_g.max())
        ds = s[1] - s[0]
        cdf = np.concatenate(([0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * ds)))
        total = cdf[-1]
        if not total > 0.0:
            return s, np.full_like(s, np.nan), math.nan
        x3g = np.exp(3.0 * s) * g
        mean_x3 = float(np.sum(0.5 * (x3g[1:] + x3g[:-1]) * ds) / total)
        return s, cdf / total, mean_x3

    @property
    def min_radius_m(self) -> float:
        return 0.5 * float(self.d_min_m)

    @property
    def max_radius_m(self) -> float:
        return 0.5 * float(self.d_max_m)

    def mass_cdf(self, diameter_m: np.ndarray) -> np.ndarray:
        """Truncated mass fraction finer than ``diameter_m`` (any shape, m), in [0, 1].

        Evaluated as ``(1 - exp(u_lo - u)) / (1 - exp(u_lo - u_hi))`` with ``u = (x/xc)**n``,
        which equals ``(P(x) - P(d_min)) / (P(d_max) - P(d_min))`` without underflow.
        """
        xc, n = self.characteristic_size_m, self.uniformity_index
        x = np.clip(np.asarray(diameter_m, dtype=np.float64), self.d_min_m, self.d_max_m)
        u_lo, u_hi = (self.d_min_m / xc) ** n, (self.d_max_m / xc) ** n
        return np.expm1(u_lo - (x / xc) ** n) / np.expm1(u_lo - u_hi)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` radii (half diameters), m, shape ``(n,)``, by number."""
        s, cdf, _ = self._table
        diameters = np.exp(np.interp(rng.random(_check_count(n)), cdf, s))
        return 0.5 * np.clip(diameters, self.d_min_m, self.d_max_m)

    def mean_volume_m3(self) -> float:
        """Mean particle volume by number, m^3: ``pi/6 E_N[x**3]``."""
        return math.pi / 6.0 * self._table[2]


def particle_count_for_volume(
    distribution: RadiusDistribution, bulk_volume_m3: float, solid_fraction: float
) -> int:
    """Number of particles that fill ``bulk_volume_m3`` (m^3) at ``solid_fraction`` (0..1)."""
    _check_positive("bulk_volume_m3", bulk_volume_m3)
    if not 0.0 < solid_fraction < 1.0:
        raise ConfigError(f"solid_fraction must lie in (0, 1), got {solid_fraction!r}")
    return round(bulk_volume_m3 * solid_fraction / distribution.mean_volume_m3())


_KINDS: dict[str, tuple[type, tuple[str, ...]]] = {
    "uniform": (UniformRadius, ("r_min_m", "r_max_m")),
    "discrete": (DiscreteFractions, ("radii_m", "mass_fractions")),
    "rosin_rammler": (
        RosinRammler,
        ("characteristic_size_m", "uniformity_index", "d_min_m", "d_max_m"),
    ),
}


def from_config(config: Mapping[str, Any]) -> UniformRadius | DiscreteFractions | RosinRammler:
    """Build a distribution from ``{"kind": ..., <fields>}``; fields are SI as in the classes.

    Examples: ``{"kind": "uniform", "r_min_m": 0.01, "r_max_m": 0.02}``,
    ``{"kind": "discrete", "radii_m": [0.01, 0.02], "mass_fractions": [0.4, 0.6]}``,
    ``{"kind": "rosin_rammler", "characteristic_size_m": 0.05, "uniformity_index": 2.0,
    "d_min_m": 0.02, "d_max_m": 0.1}``.
    """
    if not isinstance(config, Mapping):
        raise ConfigError(f"size distribution config must be a mapping, got {type(config)}")
    kind = config.get("kind")
    if kind not in _KINDS:
        raise ConfigError(
            f"unknown size distribution kind {kind!r}; valid kinds: {', '.join(sorted(_KINDS))}"
        )
    cls, fields = _KINDS[kind]
    given = set(config) - {"kind"}
    missing = [f for f in fields if f not in given]
    extra = sorted(given - set(fields))
    if missing or extra:
        raise ConfigError(
            f"size distribution {kind!r} takes exactly {', '.join(fields)}; "
            f"missing: {missing or 'none'}, unexpected: {extra or 'none'}"
        )
    values: dict[str, Any] = {}
    for f in fields:
        v = config[f]
        try:
            values[f] = tuple(float(x) for x in v) if kind == "discrete" else float(v)
        except (TypeError, ValueError) as err:
            raise ConfigError(f"size distribution {kind!r}: bad value for {f}: {v!r}") from err
    return cls(**values)
