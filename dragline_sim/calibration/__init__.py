"""The calibration model: DEM micro-parameters from measured formation properties (thesis 3.2.3-
3.2.5, 3.4.1-3.4.2, 5.1-5.2, Tables 3.1-3.3 and 5.1, Appendices A and B).

Given a formation's Young's modulus, resilient modulus, Poisson's ratio and friction coefficient
(SI, positive nu), it predicts the PFC contact parameters the virtual triaxial test needs to
reproduce them: effective modulus E* (Pa), friction mu and, beyond the thesis (which fixed
k* = 1), the stiffness ratio k*.

Layers, in one direction:

* ``errors``, ``reference`` (the thesis's printed numbers);
* ``dataset`` (the triaxial table, SI) -> ``features`` (eq. 3.27 and the five higher-order
  terms, in the thesis's GPa and sign);
* ``models`` (one target: split, random search of XGBoost, polynomial baseline, RMSE / R^2) ->
  ``calibrator`` (all targets: :class:`CalibrationModel`, save and load);
* ``evaluation`` (cumulative gains, learning curves, partial dependence) and ``appendix_b``
  (the thesis's Appendix B table, its re-fit and the scores of its printed predictions);
* ``plots`` -> ``report`` (``figures.json``, Markdown, PNGs).
"""

from dragline_sim.calibration.appendix_b import (
    APPENDIX_B_CSV,
    AppendixBEvaluation,
    AppendixBTable,
    appendix_b_features,
    evaluate_appendix_b,
    parse_appendix_b,
    read_appendix_b_csv,
    thesis_prediction_scores,
    write_appendix_b_csv,
)
from dragline_sim.calibration.calibrator import (
    CalibrationModel,
    CalibrationTraining,
    load_calibration_model,
    save_calibration_model,
    train_calibration_model,
)
from dragline_sim.calibration.dataset import (
    PREDICTORS,
    TARGETS,
    CalibrationDataset,
    dataset_from_columns,
    read_dataset_csv,
    write_dataset_csv,
)
from dragline_sim.calibration.errors import CalibrationDataError, CalibrationModelFileError
from dragline_sim.calibration.evaluation import (
    cumulative_gains,
    learning_curve_rmse,
    partial_dependence_curve,
)
from dragline_sim.calibration.features import (
    FEATURE_NAMES,
    FEATURE_NAMES_WITHOUT_RESILIENT,
    dataset_features,
    features_from_si,
    thesis_features,
    thesis_shear_modulus,
)
from dragline_sim.calibration.models import SearchSettings
from dragline_sim.calibration.report import (
    calibration_figures,
    calibration_markdown,
    write_calibration_report,
)

__all__ = [
    "APPENDIX_B_CSV",
    "FEATURE_NAMES",
    "FEATURE_NAMES_WITHOUT_RESILIENT",
    "PREDICTORS",
    "TARGETS",
    "AppendixBEvaluation",
    "AppendixBTable",
    "CalibrationDataError",
    "CalibrationDataset",
    "CalibrationModel",
    "CalibrationModelFileError",
    "CalibrationTraining",
    "SearchSettings",
    "appendix_b_features",
    "calibration_figures",
    "calibration_markdown",
    "cumulative_gains",
    "dataset_features",
    "dataset_from_columns",
    "evaluate_appendix_b",
    "features_from_si",
    "learning_curve_rmse",
    "load_calibration_model",
    "parse_appendix_b",
    "partial_dependence_curve",
    "read_appendix_b_csv",
    "read_dataset_csv",
    "save_calibration_model",
    "thesis_features",
    "thesis_prediction_scores",
    "thesis_shear_modulus",
    "train_calibration_model",
    "write_appendix_b_csv",
    "write_calibration_report",
    "write_dataset_csv",
]
