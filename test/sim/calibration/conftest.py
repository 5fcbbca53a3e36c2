"""A synthetic triaxial dataset with a known smooth inverse map, and a small trained model."""

from __future__ import annotations

import numpy as np
import pytest

from dragline_sim.calibration import SearchSettings, dataset_from_columns, train_calibration_model

# Five draws, three folds, a narrow range of rounds: enough to tell the models apart, fast.
SMALL_RANGES = {
    "eta": (0.05, 0.3),
    "max_depth": (2, 6),
    "gamma": (0.0, 0.1),
    "colsample_bytree": (0.5, 1.0),
    "min_child_weight": (0, 3),
    "subsample": (0.7, 1.0),
    "nrounds": (50, 200),
}
SMALL_SEARCH = SearchSettings(n_iter=5, cv_folds=3, seed=1, ranges=SMALL_RANGES)


def _logistic(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def synthetic_columns(rows: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Properties drawn in the thesis's ranges (Table 3.7); each micro-parameter a steep but
    smooth (logistic) function of them, which a quadratic cannot follow."""
    rng = np.random.default_rng(seed)
    youngs_gpa = rng.uniform(0.15, 0.40, rows)
    resilient_gpa = youngs_gpa * rng.uniform(0.75, 0.95, rows)
    nu = rng.uniform(0.2, 0.8, rows)
    mu_f = rng.uniform(0.25, 0.50, rows)
    return {
        "youngs_modulus": youngs_gpa * 1e9,
        "resilient_modulus": resilient_gpa * 1e9,
        "poisson_ratio": nu,
        "friction_coefficient": mu_f,
        "effective_modulus": (2.0 + 6.0 * _logistic((mu_f - 0.37) / 0.01)) * 1e9,
        "friction": 0.3 + 1.5 * _logistic((nu - 0.5) / 0.02) + 0.5 * youngs_gpa,
        "stiffness_ratio": 0.6 + 0.8 * _logistic((youngs_gpa - 0.27) / 0.01),
    }


@pytest.fixture(scope="session")
def synthetic_dataset():
    return dataset_from_columns(synthetic_columns(300), source="synthetic (test conftest)")


@pytest.fixture(scope="session")
def small_training(synthetic_dataset):
    return train_calibration_model(synthetic_dataset, SMALL_SEARCH, code="test")


@pytest.fixture(scope="session")
def rolling_training():
    """A training on synthetic columns where mu_r varies: a steep function of mu_f."""
    columns = synthetic_columns(300)
    columns["rolling_friction"] = 1.5 * _logistic((columns["friction_coefficient"] - 0.4) / 0.01)
    dataset = dataset_from_columns(columns, source="synthetic with mu_r (test conftest)")
    return train_calibration_model(dataset, SMALL_SEARCH, code="test"), columns
