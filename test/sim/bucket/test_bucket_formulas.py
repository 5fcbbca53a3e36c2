"""Eq. 3.32-3.37 against values computed by hand from the printed equations."""

from __future__ import annotations

import math

import pytest

from dragline_sim.bucket import formulas


def test_drag_force_terms_by_hand() -> None:
    # 20 m^3 of particles at 2900 kg/m^3, a 37 t bucket, mu_sm 0.58, 10 degrees, alpha 0.4,
    # 150 kN on the lip, accelerating at 0.1 m/s^2
    rho, volume, bucket, mu, theta, alpha, f4, acc = (
        2900,
        20.0,
        37000,
        0.58,
        math.radians(10),
        0.4,
        1.5e5,
        0.1,
    )
    f1 = 2900 * 9.81 * 20.0  # eq. 3.32
    f2 = 0.58 * (f1 + 37000 * 9.81) * math.cos(theta)  # eq. 3.34
    f3 = 0.58 * 0.4 * f1  # eq. 3.35
    f5 = (2900 * 20.0 + 37000) * 0.1  # M_SL (3.33) times the acceleration
    terms = formulas.drag_force_terms(rho, volume, bucket, mu, theta, alpha, f4, acc)
    assert terms.f1_payload == pytest.approx(f1)
    assert terms.f2_floor_friction == pytest.approx(f2)
    assert terms.f3_payload_friction == pytest.approx(f3)
    assert terms.f5_inertia == pytest.approx(f5)
    assert terms.drag_force == pytest.approx(f2 + f3 + f4 + f5)
    printed = formulas.drag_force_as_printed(rho, volume, bucket, mu, theta, alpha, f4, acc)
    assert printed == pytest.approx(
        f5 + 0.58 * (f1 + 37000 * 9.81 + 0.4 * f1 + f4) * math.cos(theta)
    )


def test_drag_energy_by_hand() -> None:
    # eq. 3.37: (rho_f sum V + rho_b V_b)(v^2/2 + g x)
    energy = formulas.drag_energy(2900, 20.0, 37000, 1.75, 20.8)
    assert energy == pytest.approx((58000 + 37000) * (0.5 * 1.75**2 + 9.81 * 20.8))


def test_alpha_outside_unit_interval_is_rejected() -> None:
    with pytest.raises(ValueError, match="alpha_f"):
        formulas.drag_force_terms(2900, 1.0, 1.0, 0.5, 0.0, 1.5, 0.0, 0.0)
