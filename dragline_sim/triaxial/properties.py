"""Material properties from triaxial curves (thesis eq. 3.23-3.27) and the failure envelope.

Pure functions on arrays; compression positive; SI units (Pa). The thesis prints the
equations without saying over which part of the curve they are evaluated (its Figures 3.5 and
3.6 show the construction, not the numbers), so each definition below says what is taken:

- eq. 3.23, Young's modulus E_ym = |d sigma_a / d eps_a|: the least-squares slope of axial
  stress against axial strain over the pre-peak records whose deviator lies within
  ``modulus_range`` (default 10 % to 50 %) of the peak deviator. Under a constant lateral
  stress this is Young's modulus of a linear elastic solid exactly.
- eq. 3.24, resilient modulus E_rm = |sigma_d / delta eps_a|: the secant of deviator over axial
  strain (both from the start of loading) where the deviator first reaches
  ``resilient_fraction`` (default 50 %) of its peak (linear interpolation between records). For
  a monotonic test this is the secant (E_50) modulus; the thesis's Table 3.3 has E_rm slightly
  below E_ym (0.235 against 0.280 GPa), as a secant below a tangent is.
- eq. 3.25, Poisson's ratio: the conventional, positive nu = -d eps_r / d eps_a (least squares
  over the same records as E_ym), eps_r the mean lateral strain, both compression positive. The
  thesis writes v_pr = -(delta eps_r / delta eps_a) and reports it negative (Table 3.3: -0.36,
  Table 3.4: -0.43, "0.43 is acceptable"), i.e. its radial strain has the opposite sign
  convention: v_pr(thesis) = -nu (:func:`thesis_poisson_ratio`).
- eq. 3.26, friction coefficient mu_f = sigma_f / (2 (0.5 sigma_f + p_c)) = q_f / (q_f + 2 p_c)
  with sigma_f the peak *deviatoric* stress q_f. With sigma_1 = p_c + q_f, sigma_3 = p_c this is
  (sigma_1 - sigma_3) / (sigma_1 + sigma_3) = sin(phi), the mobilised friction angle of a
  cohesionless material at the peak.
- eq. 3.27, shear modulus E_sm = E_ym / (2 (1 + v_pr)) evaluated *with the thesis's negative
  v_pr*, as its tables do: Table 3.3 gives 0.280 / (2 (1 - 0.36)) = 0.219 (printed 0.215) and
  Table 3.4 gives 0.257 / (2 (1 - 0.43)) = 0.225 (printed 0.225). So the thesis's E_sm is
  E_ym / (2 (1 - nu)), not the elastic shear modulus G = E / (2 (1 + nu)); both are returned
  (``shear_modulus_pa`` is the thesis's feature, ``elastic_shear_modulus_pa`` is G).
- The Mohr-Coulomb envelope over several confining pressures: the least-squares line
  sigma_1f = N sigma_3 + A (with sigma_3 = p_c), N = (1 + sin phi) / (1 - sin phi),
  A = 2 c sqrt(N); in triaxial terms q_f = (N - 1) p_c + A.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from dragline_sim.errors import ConfigError, DraglineSimError

__all__ = [
    "MohrCoulomb",
    "PropertyError",
    "TriaxialProperties",
    "centred_mean",
    "elastic_shear_modulus",
    "friction_angle_deg",
    "friction_coefficient",
    "modulus_records",
    "mohr_coulomb",
    "peak",
    "poisson_from_thesis",
    "poisson_ratio",
    "resilient_modulus",
    "thesis_poisson_ratio",
    "thesis_shear_modulus",
    "triaxial_properties",
    "youngs_modulus",
]


class PropertyError(DraglineSimError):
    """A property cannot be read from the curve (too few records, no peak)."""


def centred_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Running mean (R,) over ``window`` records centred on each (shrunk at the ends)."""
    values = np.asarray(values, dtype=float)
    half = max(0, int(window) // 2)
    total = np.cumsum(np.concatenate([[0.0], values]))
    index = np.arange(len(values))
    lo = np.maximum(index - half, 0)
    hi = np.minimum(index + half + 1, len(values))
    return (total[hi] - total[lo]) / (hi - lo)


def peak(deviator: np.ndarray, window: int = 1) -> tuple[int, float]:
    """(index, value) of the peak of the deviator (R,) Pa after a centred running mean."""
    smooth = centred_mean(deviator, window)
    if len(smooth) == 0 or not np.nanmax(smooth) > 0:
        raise PropertyError("the deviatoric stress never rises above zero: no peak to read")
    index = int(np.nanargmax(smooth))
    return index, float(smooth[index])


def modulus_records(
    deviator: np.ndarray, peak_index: int, peak_value: float, fraction_range: Sequence[float]
) -> np.ndarray:
    """Indices of the initial records with lo q_f <= sigma_d <= hi q_f: those before the
    deviator first exceeds hi q_f (and before the peak)."""
    deviator = np.asarray(deviator, dtype=float)
    lo, hi = fraction_range
    before = np.arange(peak_index + 1)
    above = np.flatnonzero(deviator[before] > hi * peak_value)
    end = int(above[0]) if len(above) else peak_index + 1
    candidates = np.arange(end)
    return candidates[deviator[candidates] >= lo * peak_value]


def _slope(x: np.ndarray, y: np.ndarray, what: str) -> float:
    if len(x) < 3:
        raise PropertyError(
            f"{what}: only {len(x)} records in the modulus range; lower record_strain_interval "
            "or widen modulus_range"
        )
    return float(np.polyfit(np.asarray(x, dtype=float), np.asarray(y, dtype=float), 1)[0])


def youngs_modulus(axial_strain: np.ndarray, axial_stress: np.ndarray, records) -> float:
    """E_ym (Pa), eq. 3.23: |slope| of sigma_a (R,) Pa against eps_a (R,) over ``records``."""
    records = np.asarray(records, dtype=int)
    return abs(_slope(axial_strain[records], axial_stress[records], "Young's modulus"))


def poisson_ratio(axial_strain: np.ndarray, radial_strain: np.ndarray, records) -> float:
    """nu = -d eps_r / d eps_a (conventional sign, positive for a bulging specimen), eq. 3.25."""
    records = np.asarray(records, dtype=int)
    return -_slope(axial_strain[records], radial_strain[records], "Poisson's ratio")


def thesis_poisson_ratio(nu: float) -> float:
    """The thesis's v_pr (Tables 3.3-3.4, negative) for a conventional nu: v_pr = -nu."""
    return -nu


def poisson_from_thesis(v_pr: float) -> float:
    """The conventional nu for a thesis v_pr: nu = -v_pr."""
    return -v_pr


def resilient_modulus(
    axial_strain: np.ndarray, deviator: np.ndarray, peak_value: float, fraction: float = 0.5
) -> float:
    """E_rm (Pa), eq. 3.24: sigma_d / eps_a where sigma_d first reaches ``fraction`` of the peak.

    The strain at that level is interpolated linearly between the two records around it.
    """
    level = fraction * peak_value
    deviator = np.asarray(deviator, dtype=float)
    above = np.flatnonzero(deviator >= level)
    if len(above) == 0 or above[0] == 0:
        raise PropertyError(
            f"resilient modulus: the deviator does not cross {fraction:.0%} of its peak after "
            "the first record; lower record_strain_interval"
        )
    j = int(above[0])
    w = (level - deviator[j - 1]) / (deviator[j] - deviator[j - 1])
    strain = axial_strain[j - 1] + w * (axial_strain[j] - axial_strain[j - 1])
    if not strain > 0:
        raise PropertyError("resilient modulus: no axial strain at the secant point")
    return float(level / strain)


def friction_coefficient(failure_deviator_pa: float, pressure_pa: float) -> float:
    """mu_f = sigma_f / (2 (0.5 sigma_f + p_c)), eq. 3.26 (= sin phi, cohesionless)."""
    return failure_deviator_pa / (2.0 * (0.5 * failure_deviator_pa + pressure_pa))


def friction_angle_deg(mu_f: float) -> float:
    """phi (degrees) with sin phi = mu_f (eq. 3.26 read as a Mohr-Coulomb angle, c = 0)."""
    return math.degrees(math.asin(mu_f))


def thesis_shear_modulus(youngs_modulus_pa: float, v_pr: float) -> float:
    """E_sm = E_ym / (2 (1 + v_pr)), eq. 3.27, with the thesis's (negative) v_pr."""
    return youngs_modulus_pa / (2.0 * (1.0 + v_pr))


def elastic_shear_modulus(youngs_modulus_pa: float, nu: float) -> float:
    """G = E / (2 (1 + nu)) of an isotropic elastic solid, nu conventional (positive)."""
    return youngs_modulus_pa / (2.0 * (1.0 + nu))


@dataclass(frozen=True)
class TriaxialProperties:
    """The properties of one test (Pa and dimensionless; see the module docstring)."""

    youngs_modulus_pa: float
    resilient_modulus_pa: float
    poisson_ratio: float
    thesis_poisson_ratio: float
    shear_modulus_pa: float
    elastic_shear_modulus_pa: float
    friction_coefficient: float
    friction_angle_deg: float
    peak_deviatoric_stress_pa: float
    peak_axial_stress_pa: float
    peak_axial_strain: float
    final_deviatoric_stress_pa: float
    modulus_record_count: int

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def triaxial_properties(
    axial_strain: np.ndarray,
    radial_strain: np.ndarray,
    axial_stress: np.ndarray,
    pressure_pa: float,
    *,
    modulus_range: Sequence[float] = (0.1, 0.5),
    resilient_fraction: float = 0.5,
    smoothing_window: int = 1,
) -> TriaxialProperties:
    """All properties of one test from its records (R,): eps_a, eps_r (-), sigma_a (Pa).

    The deviator is sigma_a - p_c; its peak is read after a centred running mean over
    ``smoothing_window`` records (the noise of a few hundred to a few thousand grains would
    bias a raw maximum upwards); the moduli use the raw records.
    """
    axial_strain = np.asarray(axial_strain, dtype=float)
    radial_strain = np.asarray(radial_strain, dtype=float)
    axial_stress = np.asarray(axial_stress, dtype=float)
    _check_inputs(axial_strain, radial_strain, axial_stress, pressure_pa, resilient_fraction)
    if isinstance(smoothing_window, bool) or not isinstance(smoothing_window, int | np.integer):
        raise ConfigError(f"smoothing_window must be an integer >= 1, got {smoothing_window!r}")
    if smoothing_window < 1:
        raise ConfigError(f"smoothing_window must be an integer >= 1, got {smoothing_window}")
    deviator = axial_stress - pressure_pa
    index, q_f = peak(deviator, smoothing_window)
    records = modulus_records(deviator, index, q_f, modulus_range)
    e_ym = youngs_modulus(axial_strain, axial_stress, records)
    nu = poisson_ratio(axial_strain, radial_strain, records)
    v_pr = thesis_poisson_ratio(nu)
    mu_f = friction_coefficient(q_f, pressure_pa)
    return TriaxialProperties(
        youngs_modulus_pa=e_ym,
        resilient_modulus_pa=resilient_modulus(axial_strain, deviator, q_f, resilient_fraction),
        poisson_ratio=nu,
        thesis_poisson_ratio=v_pr,
        shear_modulus_pa=thesis_shear_modulus(e_ym, v_pr),
        elastic_shear_modulus_pa=elastic_shear_modulus(e_ym, nu),
        friction_coefficient=mu_f,
        friction_angle_deg=friction_angle_deg(mu_f),
        peak_deviatoric_stress_pa=q_f,
        peak_axial_stress_pa=q_f + pressure_pa,
        peak_axial_strain=float(axial_strain[index]),
        final_deviatoric_stress_pa=float(centred_mean(deviator, smoothing_window)[-1]),
        modulus_record_count=len(records),
    )


def _check_inputs(axial_strain, radial_strain, axial_stress, pressure_pa, fraction) -> None:
    """A test's records are three finite series of one length; p_c > 0; fraction in (0, 1)."""
    if not (np.ndim(pressure_pa) == 0 and math.isfinite(pressure_pa) and pressure_pa > 0):
        raise ConfigError(
            f"pressure_pa (confining pressure p_c) must be positive, got {pressure_pa}"
        )
    if not 0.0 < fraction < 1.0:
        raise ConfigError(f"resilient_fraction must lie in (0, 1), got {fraction}")
    series = {"axial_strain": axial_strain, "radial_strain": radial_strain,
              "axial_stress": axial_stress}  # fmt: skip
    shapes = {name: a.shape for name, a in series.items()}
    if len(set(shapes.values())) != 1 or axial_strain.ndim != 1:
        raise ConfigError(f"the records must be 1-D series of one length, got shapes {shapes}")
    for name, values in series.items():
        if not np.all(np.isfinite(values)):
            raise ConfigError(f"{name} holds NaN or inf (first at record "
                              f"{int(np.argmin(np.isfinite(values)))})")  # fmt: skip


@dataclass(frozen=True)
class MohrCoulomb:
    """The failure envelope over confining pressures.

    friction_angle_deg: phi; cohesion_pa: c (may come out slightly negative for a
    cohesionless material: it is a fit); slope, intercept_pa: q_f = slope p_c + intercept
    (slope = N - 1, intercept = 2 c sqrt(N)); r_squared of sigma_1f against sigma_3.
    """

    friction_angle_deg: float
    cohesion_pa: float
    slope: float
    intercept_pa: float
    r_squared: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def mohr_coulomb(
    pressures_pa: Sequence[float], failure_deviators_pa: Sequence[float]
) -> MohrCoulomb:
    """Fit sigma_1f = N sigma_3 + A to (p_c, q_f) pairs (K,), K >= 2 distinct pressures."""
    sigma_3 = np.asarray(pressures_pa, dtype=float)
    if not np.all(np.isfinite(sigma_3) & (sigma_3 > 0)):
        raise ConfigError(f"confining pressures must be positive, got {sigma_3.tolist()}")
    sigma_1 = sigma_3 + np.asarray(failure_deviators_pa, dtype=float)
    if len(sigma_3) < 2 or len(np.unique(sigma_3)) < 2:
        raise PropertyError("a Mohr-Coulomb fit needs tests at two or more confining pressures")
    n_phi, a = np.polyfit(sigma_3, sigma_1, 1)
    if not n_phi > 1.0:
        raise PropertyError(
            f"the failure envelope's slope sigma_1/sigma_3 = {n_phi:.3g} is not above 1: no "
            "positive friction angle (check the tests' peaks)"
        )
    sin_phi = (n_phi - 1.0) / (n_phi + 1.0)
    residual = sigma_1 - (n_phi * sigma_3 + a)
    spread = float(np.sum((sigma_1 - sigma_1.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residual**2)) / spread if spread > 0 else 1.0
    return MohrCoulomb(
        friction_angle_deg=math.degrees(math.asin(sin_phi)),
        cohesion_pa=float(a / (2.0 * math.sqrt(n_phi))),
        slope=float(n_phi - 1.0),
        intercept_pa=float(a),
        r_squared=r2,
    )
