"""Numbers printed in the thesis that the calibration model is checked against.

Units are the thesis's: moduli in GPa, Poisson's ratio in the thesis's sign (``v_pr = -nu``,
negative). Nothing here is computed; each constant names the table it is copied from.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = [
    "CARET_XGBTREE_RANGES",
    "TABLE_3_1_EMOD",
    "TABLE_3_3_INPUTS",
    "TABLE_3_3_FEATURES",
    "TABLE_3_3_OUTPUTS",
    "TABLE_5_1",
]

# Table 5.1: held-out RMSE and R^2 on the thesis's test rows ("170 triaxial tests"). E* in GPa.
# Appendix B's printed prediction columns reproduce all eight numbers to four decimals on its 163
# rows (see ``appendix_b.thesis_prediction_scores``).
TABLE_5_1 = MappingProxyType(
    {
        "polynomial": MappingProxyType(
            {
                "effective_modulus": MappingProxyType({"rmse": 2.0555, "r2": 0.2497}),
                "friction": MappingProxyType({"rmse": 4.0000, "r2": -43.4603}),
            }
        ),
        "xgboost": MappingProxyType(
            {
                "effective_modulus": MappingProxyType({"rmse": 1.6072, "r2": 0.5413}),
                "friction": MappingProxyType({"rmse": 0.3462, "r2": 0.6670}),
            }
        ),
    }
)

# Table 3.1, emod row (XGBoost R/caret names). The fric row is garbled in the text: it prints six
# of the seven values (0.6762885, 0.1604142, 0.1745362, 7, 0.7747859, 724) out of column order.
TABLE_3_1_EMOD = MappingProxyType(
    {
        "eta": 0.5325723,
        "max_depth": 9,
        "gamma": 0.3462468,
        "colsample_bytree": 0.3800338,
        "min_child_weight": 4,
        "subsample": 0.9995035,
        "nrounds": 892,
    }
)

# The random-search ranges. Appendix A lists 100 of the 200 tried combinations (sorted by eta, up
# to 0.3083; Table 3.1's emod eta 0.5326 is not among them). Every listed value lies inside the
# ranges of R caret's random search for ``xgbTree``, which the thesis (R, RStudio) used:
# (low, high) for uniform draws, integers inclusive for max_depth, min_child_weight and nrounds.
CARET_XGBTREE_RANGES = MappingProxyType(
    {
        "eta": (0.001, 0.6),
        "max_depth": (1, 10),
        "gamma": (0.0, 10.0),
        "colsample_bytree": (0.3, 0.7),
        "min_child_weight": (0, 20),
        "subsample": (0.25, 1.0),
        "nrounds": (1, 1000),
    }
)

# Table 3.3: the Newlands (Rangals formation) properties, GPa and thesis sign.
TABLE_3_3_INPUTS = MappingProxyType(
    {"resilient_gpa": 0.235, "youngs_gpa": 0.280, "v_pr": -0.360, "friction_coefficient": 0.870}
)
# Table 3.3's generated features as printed (three decimals). E_sm, (E_sm)^2 and the product
# agree with v_pr = -0.35, not the printed -0.360 (which gives 0.219, 0.048 and 0.021), and the
# product is printed positive although eq. 3.27's v_pr is negative.
TABLE_3_3_FEATURES = MappingProxyType(
    {
        "shear_modulus_gpa": 0.215,
        "fric_coeff_sq": 0.757,
        "res_modulus_gpa_sq": 0.055,
        "yng_modulus_gpa_sq": 0.078,
        "shear_modulus_gpa_sq": 0.046,
        "fric_res_yng_psn": 0.020,
    }
)
TABLE_3_3_OUTPUTS = MappingProxyType(
    {"effective_modulus_gpa": 28.29259, "friction": 0.871712, "stiffness_ratio": 1.0}
)
