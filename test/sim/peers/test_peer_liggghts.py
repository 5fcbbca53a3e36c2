"""LIGGGHTS peer runner: file formats, the contact mapping, and real (CI-sized) runs.

Tests marked ``needs_liggghts`` run the installed ``liggghts`` (Debian package liggghts 3.8.0)
and are skipped without it. Each real run is small (a few hundred spheres, a few seconds).
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from dragline_sim.dem.analysis import bed_height, packing_fraction
from dragline_sim.peers import liggghts
from dragline_sim.peers.liggghts import (
    FlatBlade,
    LiggghtsContact,
    LiggghtsError,
    blade_script,
    particle_steps_per_s,
    read_blade_force,
    read_last_dump,
    run_liggghts,
    settle_script,
    write_blade_stl,
    write_data_file,
)

needs_liggghts = pytest.mark.skipif(
    shutil.which("liggghts") is None, reason="liggghts not installed (apt-get install liggghts)"
)
needs_mpirun = pytest.mark.skipif(shutil.which("mpirun") is None, reason="mpirun not installed")

RADIUS = 0.005  # m
DENSITY = 2500.0  # kg/m^3
MASS = DENSITY * 4.0 / 3.0 * math.pi * RADIUS**3  # kg
BOX = 0.07  # m, side of the square box
BOX_LO = np.zeros(3)
BOX_HI = np.array([BOX, BOX, 0.25])
DT = 2e-5  # s, about 0.12 sqrt(m / kn)
CONTACT = LiggghtsContact(5e4, 2e4, gamma_n_per_s=4000.0, gamma_t_per_s=2000.0, friction=0.3)


def jittered_lattice(n: int, width: float, spacing: float, seed: int = 0) -> np.ndarray:
    """(n, 3) centres on a loose cubic lattice in [0, width]^2, filled layer by layer from z=0."""
    r = RADIUS
    xs = np.arange(1.1 * r, width - 1.1 * r + 1e-12, spacing)
    layers = math.ceil(n / len(xs) ** 2)
    zs = 1.1 * r + spacing * np.arange(layers)
    grid = np.array(np.meshgrid(xs, xs, zs, indexing="ij")).reshape(3, -1).T
    grid = grid[np.lexsort((grid[:, 0], grid[:, 1], grid[:, 2]))][:n]
    return grid + np.random.default_rng(seed).uniform(-0.05 * r, 0.05 * r, grid.shape)


# --- files and parameters, no LIGGGHTS needed --------------------------------------------------


def test_data_file_has_atom_style_sphere_columns(tmp_path: Path) -> None:
    position = np.array([[0.01, 0.02, 0.03], [0.04, 0.05, 0.06]])
    path = write_data_file(
        tmp_path / "bed.data", position, [0.005, 0.004], 2500.0, [0, 0, 0], [0.1, 0.1, 0.1]
    )
    text = path.read_text()
    assert "2 atoms" in text and "2 atom types" in text
    assert "0.0 0.1 xlo xhi" in text
    atoms = text.split("Atoms\n\n")[1].split("\n\n")[0].splitlines()
    assert [line.split() for line in atoms] == [
        ["1", "1", "0.01", "2500.0", "0.01", "0.02", "0.03"],
        ["2", "1", "0.008", "2500.0", "0.04", "0.05", "0.06"],
    ]
    assert "Velocities" not in text


def test_data_file_rejects_centre_outside_box(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="outside the box"):
        write_data_file(tmp_path / "x.data", [[0.2, 0, 0]], 0.005, 2500, [0, 0, 0], [0.1] * 3)


def test_blade_stl_is_two_triangles_at_start(tmp_path: Path) -> None:
    blade = FlatBlade(0.04, 0.1, 0.02, 0.0, 0.035, 0.1)
    text = write_blade_stl(tmp_path / "blade.stl", blade).read_text()
    vertices = np.array(
        [line.split()[1:] for line in text.splitlines() if "vertex" in line], dtype=float
    )
    assert text.count("facet normal") == 2 and vertices.shape == (6, 3)
    np.testing.assert_allclose(vertices[:, 0], 0.0)
    np.testing.assert_allclose([vertices[:, 1].min(), vertices[:, 1].max()], [0.015, 0.055])
    np.testing.assert_allclose([vertices[:, 2].min(), vertices[:, 2].max()], [0.02, 0.12])


def write_dump(path: Path, snapshots: list[np.ndarray], truncate_last: int = 0) -> None:
    lines = []
    for rows in snapshots:
        lines += ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(len(rows))]
        lines += ["ITEM: BOX BOUNDS ff ff ff", "0 1", "0 1", "0 1"]
        lines += ["ITEM: ATOMS id type x y z vx vy vz radius"]
        lines += [" ".join(f"{v:g}" for v in row) for row in rows]
    if truncate_last:
        lines = lines[:-truncate_last]
    path.write_text("\n".join(lines) + "\n")


def test_read_last_dump_takes_last_snapshot_sorted_by_id(tmp_path: Path) -> None:
    first = np.array([[1, 1, 0, 0, 0, 0, 0, 0, 0.005]])
    last = np.array([[2, 1, 0.4, 0.5, 0.6, 4, 5, 6, 0.004], [1, 1, 0.1, 0.2, 0.3, 1, 2, 3, 0.005]])
    write_dump(tmp_path / "d.dump", [first, last])
    ids, position, radius, velocity = read_last_dump(tmp_path / "d.dump")
    np.testing.assert_array_equal(ids, [1, 2])
    np.testing.assert_allclose(position, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    np.testing.assert_allclose(radius, [0.005, 0.004])
    np.testing.assert_allclose(velocity, [[1, 2, 3], [4, 5, 6]])


def test_read_last_dump_rejects_empty_file(tmp_path: Path) -> None:
    (tmp_path / "empty.dump").write_text("")
    with pytest.raises(LiggghtsError, match="no dump snapshot"):
        read_last_dump(tmp_path / "empty.dump")


def test_read_last_dump_rejects_truncated_snapshot(tmp_path: Path) -> None:
    rows = np.array([[1, 1, 0.1, 0.2, 0.3, 0, 0, 0, 0.005], [2, 1, 0.4, 0.5, 0.6, 0, 0, 0, 0.005]])
    write_dump(tmp_path / "d.dump", [rows, rows], truncate_last=1)
    with pytest.raises(LiggghtsError, match="truncated: 1 of 2"):
        read_last_dump(tmp_path / "d.dump")


def test_read_blade_force_parses_time_series(tmp_path: Path) -> None:
    path = tmp_path / "f.txt"
    path.write_text("# time_s fx_N fy_N fz_N\n0.01 -1.5 0.1 0.2\n0.02 -2.5 0.0 0.3\n")
    time_s, force = read_blade_force(path)
    np.testing.assert_allclose(time_s, [0.01, 0.02])
    np.testing.assert_allclose(force, [[-1.5, 0.1, 0.2], [-2.5, 0.0, 0.3]])
    path.write_text("# nothing yet\n")
    with pytest.raises(LiggghtsError, match="expected rows"):
        read_blade_force(path)


def test_from_engine_folds_damping_ratio_into_rate() -> None:
    m_eff = MASS / 2
    contact = LiggghtsContact.from_engine(
        5e4, 2e4, friction=0.5, m_eff_kg=m_eff, beta_n=0.2, beta_t=0.1, gamma_n_per_s=10.0
    )
    # c = 2 beta sqrt(m k) + gamma m must equal LIGGGHTS's gamma_liggghts * m.
    assert contact.gamma_n_per_s * m_eff == pytest.approx(
        2 * 0.2 * math.sqrt(m_eff * 5e4) + 10.0 * m_eff
    )
    assert contact.gamma_t_per_s * m_eff == pytest.approx(2 * 0.1 * math.sqrt(m_eff * 2e4))
    # Restitution of a linear spring-dashpot with damping ratio 0.2 (independent formula).
    assert LiggghtsContact.from_engine(5e4, 2e4, 0.5, m_eff, beta_n=0.2).restitution(
        m_eff
    ) == pytest.approx(math.exp(-math.pi * 0.2 / math.sqrt(1 - 0.04)))


def test_scripts_use_hooke_stiffness_with_mass_scaled_damping() -> None:
    wall = LiggghtsContact(6e4, 3e4, 100.0, 50.0, 0.4)
    deck = settle_script(
        data_file="bed.data",
        box_lo=BOX_LO,
        box_hi=BOX_HI,
        contact=CONTACT,
        wall_contact=wall,
        dt_s=DT,
        steps=10,
        ranks=2,
    )
    assert "processors 2 1 1" in deck
    assert "kn peratomtypepair 2 50000.0 60000.0 60000.0 60000.0" in deck
    assert "gamman peratomtypepair 2 4000.0 100.0 100.0 100.0" in deck
    assert "coefficientFriction peratomtypepair 2 0.3 0.4 0.4 0.4" in deck
    assert "model hooke/stiffness tangential history absolute_damping off" in deck
    assert deck.count("wall/gran") == 5 and "zplane 0.0" in deck and "xplane 0.07" in deck
    assert "dump trajectory" not in deck and "dump final all custom 1 settled.dump" in deck
    with_trajectory = settle_script(
        data_file="b",
        box_lo=BOX_LO,
        box_hi=BOX_HI,
        contact=CONTACT,
        dt_s=DT,
        steps=1,
        dump_every=100,
    )
    assert "dump trajectory all custom 100 trajectory.dump id type x y z vx vy vz radius" in (
        with_trajectory
    )
    assert "processors" not in settle_script(
        data_file="b", box_lo=BOX_LO, box_hi=BOX_HI, contact=CONTACT, dt_s=DT, steps=1
    )


def test_particle_steps_per_s() -> None:
    assert particle_steps_per_s(40_000, 5_000, 2.0) == 1e8
    with pytest.raises(ValueError):
        particle_steps_per_s(1, 1, 0.0)


def test_missing_liggghts_says_how_to_install(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(liggghts.shutil, "which", lambda name: None)
    with pytest.raises(LiggghtsError, match="apt-get install liggghts"):
        run_liggghts("units si\n", tmp_path)


# --- real LIGGGHTS runs ------------------------------------------------------------------------


@needs_liggghts
def test_failing_deck_raises_with_log_tail(tmp_path: Path) -> None:
    with pytest.raises(LiggghtsError, match=r"(?s)exit code 1.*Unknown command: no_such_command"):
        run_liggghts("units si\nno_such_command 1 2\n", tmp_path)


def two_body_deck(data_file: str) -> str:
    """2 ms without gravity at dt = 1 us: one collision, well resolved."""
    return settle_script(
        data_file=data_file,
        box_lo=[0, 0, 0],
        box_hi=[0.04, 0.04, 0.05],
        contact=CONTACT,
        dt_s=1e-6,
        steps=2000,
        gravity_m_per_s2=0.0,
        thermo_every=1000,
    )


@needs_liggghts
@pytest.mark.parametrize("against", ["particle", "wall"])
def test_restitution_matches_mass_scaled_dashpot(tmp_path: Path, against: str) -> None:
    """gamman acts as gamma * m_eff * v_n, m_eff = m/2 between equal spheres and m on a wall."""
    if against == "particle":
        position, velocity = (
            [[0.02, 0.02, 0.02], [0.02, 0.02, 0.0301]],
            [[0, 0, 0.25], [0, 0, -0.25]],
        )
        m_eff, speed = MASS / 2, 0.5
    else:
        position, velocity = [[0.02, 0.02, 0.0051]], [[0, 0, -0.5]]
        m_eff, speed = MASS, 0.5
    write_data_file(
        tmp_path / "two.data", position, RADIUS, DENSITY, [0, 0, 0], [0.04, 0.04, 0.05], velocity
    )
    run_liggghts(two_body_deck("two.data"), tmp_path)
    _, _, _, v = read_last_dump(tmp_path / "settled.dump")
    rebound = v[-1, 2] - (v[0, 2] if against == "particle" else 0.0)
    assert rebound / speed == pytest.approx(CONTACT.restitution(m_eff), rel=3e-3)


@needs_liggghts
def test_sjkr_sphere_rests_where_the_engine_and_statics_put_it(tmp_path: Path) -> None:
    """``cohesion sjkr`` against the engine's contact-area cohesion: one sphere on the floor,
    k_c = 1e5 J/m^3, settles (0.4 s) at the overlap where k_n delta = m g + k_c pi (2 R delta -
    delta^2) in both codes (the statics is the independent reference; LIGGGHTS printed z =
    0.00499972595661898 m in a hand-run deck of the same set-up)."""
    from scipy.optimize import brentq

    from dragline_sim.dem.boundaries import Plane
    from dragline_sim.dem.contact import LinearContactModel
    from dragline_sim.dem.engine import Simulation

    k_c = 1.0e5
    contact = dataclasses.replace(CONTACT, cohesion_energy_density=k_c)
    write_data_file(
        tmp_path / "one.data", [[0.02, 0.02, RADIUS]], RADIUS, DENSITY, [0, 0, 0], [0.04] * 3
    )
    deck = settle_script(
        data_file="one.data", box_lo=[0, 0, 0], box_hi=[0.04] * 3, contact=contact, dt_s=DT,
        steps=20_000,
    )  # fmt: skip
    assert "cohesion sjkr" in deck and "cohesionEnergyDensity" in deck
    run_liggghts(deck, tmp_path)
    _, position, _, _ = read_last_dump(tmp_path / "settled.dump")
    kn = CONTACT.kn_N_per_m
    weight = MASS * 9.81
    delta = brentq(lambda d: kn * d - weight - k_c * math.pi * (2 * RADIUS * d - d * d), 0, RADIUS)
    sim = Simulation(
        [[0.02, 0.02, RADIUS]], RADIUS, DENSITY,
        ball_model=LinearContactModel(
            normal_stiffness=kn, shear_stiffness=CONTACT.kt_N_per_m,
            normal_damping_rate=CONTACT.gamma_n_per_s, friction=CONTACT.friction,
            cohesion_energy_density=k_c,
        ),
        planes=[Plane(point=(0, 0, 0), normal=(0, 0, 1), name="floor")], dt=DT,
    )  # fmt: skip
    sim.step(20_000)
    for z in (float(position[0, 2]), float(sim.position[0, 2])):
        assert RADIUS - z == pytest.approx(delta, rel=1e-6)
    assert delta > 1.06 * weight / kn  # the cohesion is felt


@pytest.fixture(scope="module")
def settled_bed(tmp_path_factory: pytest.TempPathFactory):
    """600 spheres dropped from a loose lattice and settled for 0.6 s; (workdir, run, dump)."""
    workdir = tmp_path_factory.mktemp("settle")
    start = jittered_lattice(600, BOX, 2.2 * RADIUS)
    write_data_file(workdir / "bed.data", start, RADIUS, DENSITY, BOX_LO, BOX_HI)
    deck = settle_script(
        data_file="bed.data",
        box_lo=BOX_LO,
        box_hi=BOX_HI,
        contact=CONTACT,
        dt_s=DT,
        steps=30_000,
        thermo_every=5000,
    )
    run = run_liggghts(deck, workdir, timeout_s=120)
    return workdir, run, read_last_dump(workdir / "settled.dump")


@needs_liggghts
def test_settled_bed_is_at_rest_inside_box_at_random_packing(settled_bed) -> None:
    _, run, (ids, position, radius, velocity) = settled_bed
    np.testing.assert_array_equal(ids, np.arange(1, 601))
    assert np.all(position - radius[:, None] > BOX_LO - 1e-4)
    assert np.all(position + radius[:, None] < BOX_HI + 1e-4)
    speed = np.linalg.norm(velocity, axis=1)  # m/s; the top layer landed at ~1.5 m/s
    # At rest, but for the odd sphere still rolling or hopping on the free surface (no rolling
    # resistance stops it).
    assert np.quantile(speed, 0.99) < 0.005 and speed.max() < 0.3
    top = bed_height(position, radius)
    r = RADIUS
    phi = packing_fraction(
        position, radius, [2 * r, 2 * r, 2 * r], [BOX - 2 * r, BOX - 2 * r, top - 3 * r]
    )
    assert 0.55 < phi < 0.66
    assert run.wall_time_s > 0 and len(run.loop_times_s) == 2
    assert run.process_wall_time_s >= run.wall_time_s


def settled_data(settled_bed, workdir: Path) -> float:
    """Write the settled bed (at rest, no contact history) as a data file; returns bed height."""
    _, _, (_, position, radius, _) = settled_bed
    write_data_file(workdir / "bed.data", position, radius, DENSITY, BOX_LO, BOX_HI)
    return bed_height(position, radius)


@needs_liggghts
def test_blade_meets_horizontal_resistance(settled_bed, tmp_path: Path) -> None:
    top = settled_data(settled_bed, tmp_path)
    blade = FlatBlade(
        width_m=0.04,
        height_m=0.08,
        bottom_z_m=top - 0.03,
        start_x_m=0.0,
        centre_y_m=BOX / 2,
        speed_m_per_s=0.1,
    )
    write_blade_stl(tmp_path / "blade.stl", blade)
    deck = blade_script(
        data_file="bed.data",
        box_lo=BOX_LO,
        box_hi=BOX_HI,
        contact=CONTACT,
        blade=blade,
        dt_s=DT,
        steps=15_000,
        force_every=500,
    )
    run_liggghts(deck, tmp_path, timeout_s=120)
    time_s, force = read_blade_force(tmp_path / "blade_force.txt")
    np.testing.assert_allclose(time_s, DT * 500 * np.arange(1, 31), rtol=1e-9)
    resistance = -force[:, 0]  # the bed pushes the blade back along -x
    weight_in_front = MASS * 9.81  # one sphere's weight (N), a floor for a 3 cm deep cut
    assert resistance.mean() > 10 * weight_in_front
    assert np.all(resistance[2:] > 0)  # pushing all the way once the blade is in the bed
    assert np.all(np.abs(force[:, 1]) < np.abs(force[:, 0]).mean())  # symmetric: small side force
    ids, position, _, _ = read_last_dump(tmp_path / "blade_final.dump")
    assert len(ids) == 600 and position[:, 0].max() < BOX


@needs_liggghts
@needs_mpirun
def test_two_ranks_run_the_same_bed(settled_bed, tmp_path: Path) -> None:
    settled_data(settled_bed, tmp_path)
    deck = settle_script(
        data_file="bed.data",
        box_lo=BOX_LO,
        box_hi=BOX_HI,
        contact=CONTACT,
        dt_s=DT,
        steps=1000,
        ranks=2,
    )
    run = run_liggghts(deck, tmp_path, ranks=2, timeout_s=120)
    assert "2 by 1 by 1 MPI processor grid" in run.log_text
    ids, position, _, velocity = read_last_dump(tmp_path / "settled.dump")
    np.testing.assert_array_equal(ids, np.arange(1, 601))
    _, before, _, _ = settled_bed[2]
    assert np.abs(position - before).max() < 0.2 * RADIUS  # a settled bed stays put
    assert particle_steps_per_s(600, 1000, run.loop_times_s[0]) > 0
