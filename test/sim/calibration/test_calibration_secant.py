"""The secant refinement's kernels (dragline_sim/calibration/secant.py), against hand algebra:
unit coordinates invert, Broyden's update satisfies the secant condition, and the local fit
recovers the exact Jacobian of a simulator that is linear in the unit coordinates."""

from __future__ import annotations

import numpy as np
import pytest

from dragline_sim.calibration import secant
from dragline_sim.calibration.errors import CalibrationDataError

TARGET = {"youngs_modulus": 0.28e9, "poisson_ratio": 0.36, "friction_coefficient": 0.87}


def test_unit_coordinates_invert_and_clip() -> None:
    parameters = {
        "effective_modulus": 1e9, "friction": 1.0, "stiffness_ratio": 2.5, "rolling_friction": 0.6,
    }  # fmt: skip
    unit = secant.to_unit(parameters)
    assert unit[0] == pytest.approx(2 / 5)  # 1e9 on the log scale 1e7-1e12
    assert unit[3] == pytest.approx(0.2)  # 0.6 of 0-3
    back = secant.from_unit(unit)
    assert back == pytest.approx(parameters)
    clipped = secant.from_unit(np.array([1.5, -1.0, 0.5, 0.5]))
    assert clipped["effective_modulus"] == pytest.approx(1e12)
    assert clipped["friction"] == pytest.approx(0.05)
    with pytest.raises(CalibrationDataError, match="> 0"):
        secant.to_unit({**parameters, "effective_modulus": -1.0})


def test_broyden_update_meets_the_secant_condition() -> None:
    rng = np.random.default_rng(0)
    jacobian = rng.normal(size=(3, 4))
    step, change = rng.normal(size=4), rng.normal(size=3)
    updated = secant.broyden_update(jacobian, step, change)
    np.testing.assert_allclose(updated @ step, change)
    orthogonal = np.array([step[1], -step[0], 0.0, 0.0])  # step . orthogonal = 0
    np.testing.assert_allclose(updated @ orthogonal, jacobian @ orthogonal)
    assert secant.broyden_update(jacobian, np.zeros(4), change) is jacobian


def _linear_simulator(unit, jacobian, offset):
    """Properties whose residual is exactly offset + jacobian @ unit."""
    r = offset + jacobian @ unit
    return {
        "youngs_modulus": TARGET["youngs_modulus"] * np.exp(r[0]),
        "poisson_ratio": TARGET["poisson_ratio"] + secant.NU_UNIT * r[1],
        "friction_coefficient": TARGET["friction_coefficient"] * np.exp(r[2]),
    }


def test_local_fit_recovers_a_linear_jacobian_and_one_step_solves_it() -> None:
    rng = np.random.default_rng(1)
    exact = np.array([[2.0, 0.0, 0.3, 0.0], [0.5, 0.0, 1.5, 0.2], [0.0, 0.4, 0.0, 1.0]])
    offset = np.array([-1.0, -0.8, -0.5])
    units = rng.uniform(0.2, 0.8, size=(40, 4))
    samples = [(secant.from_unit(u), _linear_simulator(u, exact, offset)) for u in units]
    fitted = secant.local_jacobian(samples, TARGET, neighbours=40, ridge=1e-9)
    np.testing.assert_allclose(fitted, exact, atol=1e-6)
    start = units[0]
    r = secant.residual(_linear_simulator(start, exact, offset), TARGET)
    step = secant.secant_step(fitted, r, trust_radius=10.0)
    np.testing.assert_allclose(exact @ (start + step) + offset, 0.0, atol=1e-6)
    short = secant.secant_step(fitted, r, trust_radius=0.05)
    assert np.linalg.norm(short) == pytest.approx(0.05)
    np.testing.assert_allclose(short / 0.05, step / np.linalg.norm(step))


def test_residual_refuses_an_unusable_test() -> None:
    with pytest.raises(CalibrationDataError, match="youngs_modulus"):
        secant.residual({**TARGET, "youngs_modulus": 0.0}, TARGET)


def test_a_parameter_at_its_bound_is_held_and_the_step_solved_on_the_others() -> None:
    """Residual 1 along the first row; the Jacobian says raise parameter 1 (cheapest) or 0.
    Parameter 1 sits at its upper bound, so the step uses parameter 0 alone: -1 / 2."""
    jacobian = np.array([[2.0, 4.0, 0.0, 0.0]])
    r = np.array([-1.0])
    free = secant.bounded_step(jacobian, r, np.array([0.5, 0.5, 0.5, 0.5]), trust_radius=10.0)
    np.testing.assert_allclose(free, [0.1, 0.2, 0.0, 0.0])  # least norm: J^T / |J|^2
    held = secant.bounded_step(jacobian, r, np.array([0.5, 1.0, 0.5, 0.5]), trust_radius=10.0)
    np.testing.assert_allclose(held, [0.5, 0.0, 0.0, 0.0])
    stuck = secant.bounded_step(jacobian, r, np.array([1.0, 1.0, 0.5, 0.5]), trust_radius=10.0)
    np.testing.assert_allclose(stuck, 0.0)
