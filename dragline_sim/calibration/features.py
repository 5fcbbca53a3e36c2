"""The model's input features (thesis 3.2.4), in the thesis's units and sign.

The thesis trained on moduli in GPa and Poisson's ratio in its own sign, ``v_pr = -nu`` (eq.
3.25: negative for a specimen that bulges), and its Table 3.3 and Appendix B print features in
those units, so the feature matrix is built in them too; :func:`features_from_si` converts our SI,
positive-nu columns at the boundary.

Features, in Table 3.2's order (its R names in brackets):

==================== =================================== =====================
name                 value                               Table 3.2
==================== =================================== =====================
res_modulus_gpa      E_rm, GPa                           Res_modulus
yng_modulus_gpa      E_ym, GPa                           Yng_modulus
psn_ratio            v_pr = -nu                          Psn_ratio
shear_modulus_gpa    E_sm = E_ym / (2 (1 + v_pr)), GPa   Shear_modulus
fric_coeff           mu_f                                Fric_coeff
fric_coeff_sq        mu_f^2                              Fric_coeff2
res_modulus_gpa_sq   E_rm^2                              Res_modulus2
yng_modulus_gpa_sq   E_ym^2                              Yng_modulus2
shear_modulus_gpa_sq E_sm^2                              Shear_modulus2
fric_res_yng_psn     mu_f * E_rm * E_ym * v_pr           Fric_Res_Yng_Psn
==================== =================================== =====================

The shear modulus is eq. 3.27 exactly as the thesis evaluates it, with its negative v_pr:
``E_ym / (2 (1 + v_pr)) = E_ym / (2 (1 - nu))``. That is not the elastic shear modulus
``E / (2 (1 + nu))``; Appendix B's shear-modulus column confirms the thesis's reading (0.261 GPa
and v_pr -0.58 give 0.311, printed 0.312). The product term keeps eq. 3.27's sign, negative;
Table 3.3 prints it as +0.020. The sign of a feature changes neither a tree ensemble's nor a
least-squares fit's predictions.

Without a resilient modulus (Appendix B has none) the three terms that hold E_rm are left out:
:data:`FEATURE_NAMES_WITHOUT_RESILIENT`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dragline_sim.calibration.dataset import CalibrationDataset
from dragline_sim.calibration.errors import CalibrationDataError

__all__ = [
    "FEATURE_NAMES",
    "FEATURE_NAMES_WITHOUT_RESILIENT",
    "FEATURE_UNITS",
    "PA_PER_GPA",
    "FeatureMatrix",
    "dataset_features",
    "features_from_si",
    "thesis_features",
    "thesis_poisson_ratio",
    "thesis_shear_modulus",
]

PA_PER_GPA = 1.0e9
FEATURE_NAMES = (
    "res_modulus_gpa",
    "yng_modulus_gpa",
    "psn_ratio",
    "shear_modulus_gpa",
    "fric_coeff",
    "fric_coeff_sq",
    "res_modulus_gpa_sq",
    "yng_modulus_gpa_sq",
    "shear_modulus_gpa_sq",
    "fric_res_yng_psn",
)
_USES_RESILIENT = {"res_modulus_gpa", "res_modulus_gpa_sq", "fric_res_yng_psn"}
FEATURE_NAMES_WITHOUT_RESILIENT = tuple(n for n in FEATURE_NAMES if n not in _USES_RESILIENT)
FEATURE_UNITS = {
    "res_modulus_gpa": "GPa",
    "yng_modulus_gpa": "GPa",
    "psn_ratio": "1 (thesis sign, -nu)",
    "shear_modulus_gpa": "GPa",
    "fric_coeff": "1",
    "fric_coeff_sq": "1",
    "res_modulus_gpa_sq": "GPa^2",
    "yng_modulus_gpa_sq": "GPa^2",
    "shear_modulus_gpa_sq": "GPa^2",
    "fric_res_yng_psn": "GPa^2",
}


@dataclass(frozen=True)
class FeatureMatrix:
    """Model inputs: ``values`` of shape (n, len(names)), columns named by ``names``."""

    values: np.ndarray
    names: tuple[str, ...]

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]


def thesis_poisson_ratio(poisson_ratio: ArrayLike) -> np.ndarray:
    """The thesis's v_pr (eq. 3.25) from a conventional positive Poisson's ratio: ``-nu``."""
    return -np.asarray(poisson_ratio, dtype=np.float64)


def thesis_shear_modulus(youngs_gpa: ArrayLike, v_pr: ArrayLike) -> np.ndarray:
    """Eq. 3.27 as the thesis evaluates it: ``E_ym / (2 (1 + v_pr))``, v_pr negative.

    Args:
        youngs_gpa: E_ym, any unit (the result has the same one).
        v_pr: the thesis's Poisson's ratio, ``-nu``; must be above -1.
    """
    youngs = np.asarray(youngs_gpa, dtype=np.float64)
    v = np.asarray(v_pr, dtype=np.float64)
    if np.any(1.0 + v <= 0.0):
        raise CalibrationDataError(
            "v_pr must be above -1 (nu below 1) for eq. 3.27's shear modulus; got min "
            f"{float(np.min(v))}"
        )
    return youngs / (2.0 * (1.0 + v))


def thesis_features(
    youngs_gpa: ArrayLike,
    v_pr: ArrayLike,
    friction_coefficient: ArrayLike,
    resilient_gpa: ArrayLike | None = None,
    shear_gpa: ArrayLike | None = None,
) -> FeatureMatrix:
    """The feature matrix from properties in the thesis's units (GPa, v_pr = -nu).

    Args:
        youngs_gpa, v_pr, friction_coefficient: arrays of shape (n,) (or scalars).
        resilient_gpa: E_rm in GPa; ``None`` leaves out the three terms that hold it.
        shear_gpa: E_sm in GPa where it is given (Appendix B prints it, from unrounded v_pr);
            ``None`` computes it by eq. 3.27.

    Returns:
        :data:`FEATURE_NAMES` columns, or :data:`FEATURE_NAMES_WITHOUT_RESILIENT`.
    """
    columns = {
        "yng_modulus_gpa": youngs_gpa,
        "psn_ratio": v_pr,
        "fric_coeff": friction_coefficient,
    }
    if resilient_gpa is not None:
        columns["res_modulus_gpa"] = resilient_gpa
    if shear_gpa is not None:
        columns["shear_modulus_gpa"] = shear_gpa
    arrays = _checked_columns(columns)
    e_ym, v, mu_f = arrays["yng_modulus_gpa"], arrays["psn_ratio"], arrays["fric_coeff"]
    e_sm = arrays.get("shear_modulus_gpa")
    if e_sm is None:
        e_sm = thesis_shear_modulus(e_ym, v)
    values = {
        "yng_modulus_gpa": e_ym,
        "psn_ratio": v,
        "shear_modulus_gpa": e_sm,
        "fric_coeff": mu_f,
        "fric_coeff_sq": mu_f**2,
        "yng_modulus_gpa_sq": e_ym**2,
        "shear_modulus_gpa_sq": e_sm**2,
    }
    names = FEATURE_NAMES_WITHOUT_RESILIENT
    if resilient_gpa is not None:
        e_rm = arrays["res_modulus_gpa"]
        values |= {
            "res_modulus_gpa": e_rm,
            "res_modulus_gpa_sq": e_rm**2,
            "fric_res_yng_psn": mu_f * e_rm * e_ym * v,
        }
        names = FEATURE_NAMES
    return FeatureMatrix(np.column_stack([values[n] for n in names]), names)


def _checked_columns(columns: dict[str, ArrayLike]) -> dict[str, np.ndarray]:
    arrays = {k: np.atleast_1d(np.asarray(a, dtype=np.float64)) for k, a in columns.items()}
    shapes = {k: a.shape for k, a in arrays.items()}
    if any(a.ndim != 1 for a in arrays.values()) or len(set(shapes.values())) != 1:
        raise CalibrationDataError(f"properties must be scalars or 1-D of one length: {shapes}")
    for k, a in arrays.items():
        if not np.all(np.isfinite(a)):
            raise CalibrationDataError(f"property {k!r} has non-finite values")
    return arrays


def features_from_si(
    youngs_modulus: ArrayLike,
    poisson_ratio: ArrayLike,
    friction_coefficient: ArrayLike,
    resilient_modulus: ArrayLike | None = None,
) -> FeatureMatrix:
    """The feature matrix from SI properties: moduli in Pa, conventional positive nu."""
    resilient = None if resilient_modulus is None else np.asarray(resilient_modulus) / PA_PER_GPA
    return thesis_features(
        np.asarray(youngs_modulus, dtype=np.float64) / PA_PER_GPA,
        thesis_poisson_ratio(poisson_ratio),
        friction_coefficient,
        resilient_gpa=resilient,
    )


def dataset_features(dataset: CalibrationDataset) -> FeatureMatrix:
    """All ten thesis features of a triaxial dataset."""
    return features_from_si(
        dataset.youngs_modulus,
        dataset.poisson_ratio,
        dataset.friction_coefficient,
        resilient_modulus=dataset.resilient_modulus,
    )
