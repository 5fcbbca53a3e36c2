"""The composed contact law (dem.law, dem.pieces, dem.effects) against an independent evaluation.

Reference: the equations of thesis 3.11-3.22 (and Ai et al. 2011 for rolling resistance, JKR
for cohesion) written out here with numpy vectors, one contact at a time, from the same
history; every mode a model can choose is composed and compared. Also: the history slots keep
their names and order (checkpoints), and a law has only the pieces its model names.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from dragline_sim.dem import effects, history, law, pieces
from dragline_sim.dem.boundaries import Plane
from dragline_sim.dem.contact import HISTORY_FIELDS, ROLLING_FIELDS, LinearContactModel
from dragline_sim.dem.engine import Simulation

R1, R2 = 0.005, 0.004  # m
M1, M2 = 1.3e-3, 0.7e-3  # kg
I1, I2 = 0.4 * M1 * R1**2, 0.4 * M2 * R2**2  # kg m^2
DT = 2e-5  # s
BASE = LinearContactModel(
    effective_modulus=5e7, stiffness_ratio=1.4, friction=0.45, normal_damping_ratio=0.2,
    shear_damping_ratio=0.15, normal_damping_rate=30.0, shear_damping_rate=20.0,
)  # fmt: skip
MODELS = {
    "pfc": BASE,
    "incremental": replace(BASE, normal_spring="incremental"),
    "no_tension": replace(BASE, normal_dashpot="no_tension"),
    "slip_cut": replace(BASE, shear_dashpot="slip_cut"),
    "total_limit": replace(BASE, friction_limit="total"),
    "constant": LinearContactModel(normal_stiffness=3e4, shear_stiffness=1e4, friction=0.3,
                                   normal_damping_ratio=0.1, shear_damping_ratio=0.1),
    "all_modes": replace(BASE, normal_spring="incremental", normal_dashpot="no_tension",
                         shear_dashpot="slip_cut", friction_limit="total"),
}  # fmt: skip


# --- the reference: the thesis's equations with numpy vectors --------------------------------
def _stiffness(model: LinearContactModel, facet: bool) -> tuple[float, float]:
    if model.effective_modulus is None:
        ks = model.shear_stiffness
        if ks is None:
            ks = model.normal_stiffness / model.stiffness_ratio
        return model.normal_stiffness, ks
    r, length = (R1, R1) if facet else (min(R1, R2), R1 + R2)  # eq. 3.21-3.22
    kn = math.pi * r**2 * model.effective_modulus / length  # eq. 3.19
    return kn, kn / model.stiffness_ratio  # eq. 3.20


def _reference_touch(model, overlap, n, v, row, facet=False):
    """(force on body 1 (3,), slip work, dashpot work, F_n^l, new history row)."""
    kn, ks = _stiffness(model, facet)
    mc = M1 if facet else M1 * M2 / (M1 + M2)  # eq. 3.14 (reduced mass)
    h = dict(zip(HISTORY_FIELDS, row, strict=True))
    previous = h["overlap"]
    alpha = overlap / (overlap - previous) if previous < 0 else 1.0  # eq. 3.11
    previous = 0.0 if math.isnan(previous) else previous
    vn = float(v @ n)
    t = v - vn * n
    if model.normal_spring == "incremental":
        fn = max(h["normal_force"] + kn * alpha * (overlap - previous), 0.0)
    else:
        fn = kn * overlap  # eq. 3.12
    old = np.array([h["shear_x"], h["shear_y"], h["shear_z"]])
    turned = old - (old @ n) * n
    if np.linalg.norm(turned) > 0:
        turned *= np.linalg.norm(old) / np.linalg.norm(turned)
    displacement = alpha * t * DT
    shear = turned + ks * displacement
    cn = 2 * model.normal_damping_ratio * math.sqrt(mc * kn) + model.normal_damping_rate * mc
    fd = cn * -vn  # eq. 3.13, approach positive
    if model.normal_dashpot == "no_tension":
        fd = max(fd, -fn)
    limit = model.friction * (abs(fn + fd) if model.friction_limit == "total" else fn)
    slip_work, sliding = 0.0, np.linalg.norm(shear) > limit
    if sliding:  # eq. 3.16-3.17
        capped = shear * limit / np.linalg.norm(shear)
        slipped = displacement - (capped - turned) / ks
        slip_work = 0.5 * float((turned + capped) @ slipped)
        shear = capped
    cs = 2 * model.shear_damping_ratio * math.sqrt(mc * ks) + model.shear_damping_rate * mc
    if model.shear_dashpot == "slip_cut" and sliding:
        cs = 0.0
    dashpot = -fd * n + cs * t
    old_dashpot = np.array([h["dashpot_x"], h["dashpot_y"], h["dashpot_z"]])
    dashpot_work = 0.5 * DT * float((dashpot + old_dashpot) @ v)  # eq. 3.18, trapezoidal
    kept = fn if model.normal_spring == "incremental" else h["normal_force"]  # absolute: untouched
    new_row = [*shear, kept, overlap, *dashpot]
    return -fn * n + shear + dashpot, slip_work, dashpot_work, fn, np.array(new_row)


def _reference_rolling(model, fn, kn, n, w, spring, dashpot_old, facet=False):
    """Ai et al. (2011), type C: (moment on body 1, plastic work, dashpot work)."""
    rr = R1 if facet else R1 * R2 / (R1 + R2)
    i1 = I1 + M1 * R1**2
    ir = i1 if facet else i1 * (I2 + M2 * R2**2) / (i1 + I2 + M2 * R2**2)
    kr = model.rolling_stiffness_factor * kn * (model.rolling_friction * rr) ** 2
    rolling = w - (w @ n) * n  # the twist about n is free
    turned = spring - (spring @ n) * n
    if np.linalg.norm(turned) > 0:
        turned *= np.linalg.norm(spring) / np.linalg.norm(turned)
    trial = turned - kr * rolling * DT
    cap = model.rolling_friction * rr * fn
    plastic = 0.0
    mobilised = np.linalg.norm(trial) > cap
    if mobilised:
        capped = trial * cap / np.linalg.norm(trial)
        plastic = -0.5 * float((turned + capped) @ (rolling * DT + (capped - turned) / kr))
        trial = capped
    damp = 0.0 if mobilised else 2 * model.rolling_damping_ratio * math.sqrt(ir * kr)
    d = -damp * rolling
    if np.linalg.norm(trial + d) > cap:  # shrink the dashpot so that |M| <= cap
        a, b, c = d @ d, 2 * trial @ d, trial @ trial - cap**2
        d = d * (-b + math.sqrt(max(b * b - 4 * a * c, 0.0))) / (2 * a)
    dashpot_work = -0.5 * DT * float((d + dashpot_old) @ rolling)
    return trial + d, plastic, dashpot_work


# --- cases ---------------------------------------------------------------------------------------
def _cases():
    """(history row, overlap, normal, relative velocity), from a seeded generator: a new
    contact, one that formed this step (gap before), one loaded with shear and dashpot
    history (turned into the new plane), one sliding, one separating fast (no-tension)."""
    rng = np.random.default_rng(7)
    cases = []
    for kind in ("new", "formed", "loaded", "sliding", "separating"):
        n = rng.standard_normal(3)
        n /= np.linalg.norm(n)
        v = 0.05 * rng.standard_normal(3)
        row = np.zeros(len(HISTORY_FIELDS))
        row[HISTORY_FIELDS.index("overlap")] = math.nan
        overlap = 4e-5
        if kind == "formed":
            row[HISTORY_FIELDS.index("overlap")] = -1e-5
        if kind in ("loaded", "sliding", "separating"):
            row[:] = [*(0.3 * rng.standard_normal(3)), 0.8, 3e-5, *(0.05 * rng.standard_normal(3))]
        if kind == "sliding":
            v = v + 3.0 * np.cross(n, rng.standard_normal(3))
        if kind == "separating":  # the dashpot would pull harder than the spring pushes
            v = v + 3.0 * n
            overlap = 1e-5
        cases.append(pytest.param((row, overlap, n, v), id=kind))
    return cases


@pytest.mark.parametrize("facet", [False, True], ids=["pair", "facet"])
@pytest.mark.parametrize("case", _cases())
@pytest.mark.parametrize("name", sorted(MODELS))
def test_composed_law_equals_the_equations_for_every_mode(name, case, facet) -> None:
    row, overlap, n, v = case
    model = MODELS[name]
    contact = law.compose_law(model.choices)
    table = row[None, :].copy()
    r2, m2 = (math.inf, math.inf) if facet else (R2, M2)
    fx, fy, fz, slip, dashpot, fn, fn_total, kn = contact.touch(
        overlap, *n, *v, R1, r2, M1, m2, model.parameters(), table, 0, DT
    )
    force, ref_slip, ref_dashpot, ref_fn, ref_row = _reference_touch(
        model, overlap, n, v, row, facet
    )
    np.testing.assert_allclose([fx, fy, fz], force, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose([slip, dashpot, fn], [ref_slip, ref_dashpot, ref_fn],
                               rtol=1e-10, atol=1e-18)  # fmt: skip
    np.testing.assert_allclose(table[0], ref_row, rtol=1e-12, atol=1e-15)
    assert kn == pytest.approx(_stiffness(model, facet)[0], rel=1e-15)


def test_the_cases_reach_every_branch() -> None:
    """The sliding case slides and the separating one clips the no-tension dashpot (else the
    test above would pass without testing the limit or the clip)."""
    cases = {c.id: c.values[0] for c in _cases()}
    row, overlap, n, v = cases["sliding"]
    assert _reference_touch(BASE, overlap, n, v, row)[1] > 0.0
    row, overlap, n, v = cases["separating"]
    clipped = _reference_touch(MODELS["no_tension"], overlap, n, v, row)
    full = _reference_touch(BASE, overlap, n, v, row)
    assert clipped[0] @ n != pytest.approx(full[0] @ n)


@pytest.mark.parametrize("facet", [False, True], ids=["pair", "facet"])
@pytest.mark.parametrize(("spin", "fn"), [(0.3, 0.8), (40.0, 1e-3)], ids=["elastic", "mobilised"])
def test_rolling_moment_equals_type_c_of_ai_et_al(spin: float, fn: float, facet: bool) -> None:
    model = replace(BASE, rolling_friction=0.3, rolling_damping_ratio=0.4)
    contact = law.compose_law(model.choices)
    assert contact.has_moment and contact.moment is effects.type_c_rolling
    rng = np.random.default_rng(3)
    n = np.array([0.0, 0.6, 0.8])
    w = spin * rng.standard_normal(3)
    rolling = np.array([[*(1e-6 * rng.standard_normal(3)), *(1e-7 * rng.standard_normal(3))]])
    spring, old_dashpot = rolling[0, :3].copy(), rolling[0, 3:].copy()
    kn = 4e4
    r2, m2, i2 = (math.inf,) * 3 if facet else (R2, M2, I2)
    mx, my, mz, plastic, dashpot = contact.moment(
        model.parameters(), fn, fn, kn, *n, *w, R1, r2, M1, m2, I1, i2, rolling, 0, DT
    )
    moment, ref_plastic, ref_dashpot = _reference_rolling(
        model, fn, kn, n, w, spring, old_dashpot, facet
    )
    np.testing.assert_allclose([mx, my, mz], moment, rtol=1e-10, atol=1e-20)
    np.testing.assert_allclose([plastic, dashpot], [ref_plastic, ref_dashpot], rtol=1e-9,
                               atol=1e-22)  # fmt: skip
    assert (plastic > 0.0) == (spin > 1.0)  # the fast spin mobilises the weak spring


def test_cohesion_is_the_jkr_pull_off_force_while_touching() -> None:
    model = replace(BASE, surface_energy=2.5)
    contact = law.compose_law(model.choices)
    p = model.parameters()
    assert contact.attraction(p, 1e-6, R1, R2) == pytest.approx(model.pull_off_force(R1, R2))
    assert contact.attraction(p, 1e-6, R1, math.inf) == pytest.approx(model.pull_off_force(R1))
    assert contact.attraction(p, -1e-6, R1, R2) == 0.0
    table = history.CONTACT_HISTORY.new(1)
    table[0, history.H_OVERLAP] = 2e-6
    _, _, potential = contact.stored_energy(p, table, np.zeros((0, 6)), 0, R1, R2)
    assert potential == pytest.approx(-model.pull_off_force(R1, R2) * 2e-6)


def test_a_law_has_only_the_pieces_its_model_names() -> None:
    plain = law.compose_law(BASE.choices)
    assert plain.moment is effects.no_rolling and plain.attraction is effects.no_cohesion
    assert not plain.has_moment and not plain.has_attraction
    assert law.compose_law(BASE.choices) is plain  # one compiled law per configuration
    for choice, table in (
        ("stiffness", pieces.STIFFNESSES),
        ("normal_spring", pieces.NORMAL_SPRINGS),
        ("normal_dashpot", pieces.NORMAL_DASHPOTS),
        ("shear_dashpot", pieces.SHEAR_DASHPOTS),
        ("friction_limit", pieces.FRICTION_LIMITS),
    ):
        assert getattr(BASE.choices, choice) in table
    mixed = law.select_laws((BASE.choices, replace(BASE, rolling_friction=0.2).choices))
    assert mixed.has_moment and not mixed.has_attraction and len(mixed.laws) == 2


def test_opening_a_loaded_contact_releases_its_spring_energy_as_slip() -> None:
    """Without a friction limit a shear spring can still be loaded when the contact opens;
    its energy |F_s|^2 / 2 k_s is booked as slip work and the history is cleared."""
    model = replace(BASE, friction=math.inf, normal_spring="incremental")
    contact = law.compose_law(model.choices)
    table = np.array([[0.3, -0.2, 0.1, 0.9, 2e-5, 0.01, 0.02, 0.03]])
    _, ks = _stiffness(model, facet=False)
    slip, moment_slip = contact.part(model.parameters(), table, np.zeros((0, 6)), 0, -1e-6,
                                     R1, R2)  # fmt: skip
    assert slip == pytest.approx(0.5 * (0.3**2 + 0.2**2 + 0.1**2) / ks) and moment_slip == 0.0
    expected = np.zeros(8)
    expected[history.H_OVERLAP] = -1e-6
    np.testing.assert_array_equal(table[0], expected)


def test_parameters_travel_as_rows_in_field_order() -> None:
    row = np.arange(pieces.N_PARAMETERS, dtype=float)
    assert pieces.read_parameters(row) == pieces.ContactParameters(*row)
    p = BASE.parameters()
    assert p.friction == BASE.friction and p.effective_modulus == BASE.effective_modulus


def test_history_slots_keep_their_names_and_columns() -> None:
    """Checkpoints of versions 2 and 3 hold these columns in this order; compiled code reads
    them through the offsets; a named view reads them by slot."""
    assert HISTORY_FIELDS == ("shear_x", "shear_y", "shear_z", "normal_force", "overlap",
                              "dashpot_x", "dashpot_y", "dashpot_z")  # fmt: skip
    assert ROLLING_FIELDS == ("spring_x", "spring_y", "spring_z",
                              "dashpot_x", "dashpot_y", "dashpot_z")  # fmt: skip
    assert (history.H_SHEAR, history.H_NORMAL_FORCE, history.H_OVERLAP, history.H_DASHPOT) == (
        0, 3, 4, 5,
    )  # fmt: skip
    table = history.CONTACT_HISTORY.new(2)
    assert np.isnan(table[:, history.H_OVERLAP]).all()
    table[1, history.H_SHEAR + 2] = 7.0
    assert history.CONTACT_HISTORY.named(table)["shear"][1, 2] == 7.0
    shuffled = list(reversed(HISTORY_FIELDS))
    adopted = history.CONTACT_HISTORY.adopt(table[:, ::-1], shuffled)
    np.testing.assert_array_equal(adopted, table)
    with pytest.raises(KeyError):
        history.CONTACT_HISTORY.adopt(table, [*HISTORY_FIELDS[:-1], "twist"])


def _dropped_ball() -> Simulation:
    model = replace(MODELS["all_modes"], rolling_friction=0.2, surface_energy=0.5)
    sim = Simulation(
        np.array([[0.0, 0.0, 0.0049]]), 0.005, 2500.0, ball_model=model,
        planes=[Plane(point=(0, 0, 0), normal=(0, 0, 1))], velocity=np.array([[0.1, 0, 0]]),
        dt=1e-5,
    )  # fmt: skip
    sim.step(50)
    return sim


@pytest.mark.usefixtures("one_numba_thread")
def test_checkpoints_name_their_history_columns_and_older_ones_load(tmp_path) -> None:
    sim = _dropped_ball()
    path = sim.save_checkpoint(tmp_path / "now.npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(arrays["meta_json"].tobytes().decode())
    assert meta["history_columns"] == list(HISTORY_FIELDS)
    # a version 3 file: no column names, columns as today
    del meta["history_columns"], meta["rolling_columns"]
    meta["version"] = 3
    arrays["meta_json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(tmp_path / "v3.npz", **arrays)
    # a file whose facet-slot columns were written in another order, named
    meta["version"] = 4
    meta["history_columns"] = list(reversed(HISTORY_FIELDS))
    meta["rolling_columns"] = list(ROLLING_FIELDS)
    arrays["meta_json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    arrays["history"] = arrays["history"][..., ::-1]
    arrays["slot_history"] = arrays["slot_history"][..., ::-1]
    np.savez(tmp_path / "reordered.npz", **arrays)
    resumed = [Simulation.load_checkpoint(tmp_path / f) for f in ("v3.npz", "reordered.npz")]
    sim.step(50)
    for other in resumed:
        other.step(50)
        np.testing.assert_array_equal(other.position, sim.position)
        np.testing.assert_array_equal(other.slot_history, sim.slot_history)
