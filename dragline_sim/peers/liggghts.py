"""LIGGGHTS 3.8 as a peer code: decks, data files, a runner and parsers.

The comparison runs the same bed in both codes: our packing is written as a LAMMPS data file
(:func:`write_data_file`), LIGGGHTS settles it (:func:`settle_script`) or pushes a flat blade
through it (:func:`blade_script`), :func:`run_liggghts` runs the deck, and
:func:`read_last_dump` / :func:`read_blade_force` bring the results back as arrays.

Units are SI throughout (m, kg, s, N). Atom type 1 is every particle, type 2 every wall (the
five box planes and the blade), so particle-particle and particle-wall contacts can carry
different coefficients. The contact law is ``pair_style gran model hooke/stiffness tangential
history`` with ``absolute_damping off``, optionally with ``cohesion sjkr`` and ``rolling_friction
epsd2``; see :class:`LiggghtsContact` and
``docs/liggghts_contact_mapping.md`` for what it computes and how it maps to our engine.
"""

from __future__ import annotations

import math
import mmap
import os
import re
import shutil
import signal
import subprocess
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dragline_sim.files import write_text

__all__ = [
    "PARTICLE_TYPE",
    "WALL_TYPE",
    "FlatBlade",
    "LiggghtsContact",
    "LiggghtsError",
    "LiggghtsRun",
    "blade_script",
    "particle_steps_per_s",
    "read_blade_force",
    "read_last_dump",
    "run_liggghts",
    "settle_script",
    "write_blade_stl",
    "write_data_file",
]

PARTICLE_TYPE = 1
WALL_TYPE = 2
LOG_NAME = "log.liggghts"
SCREEN_NAME = "screen.liggghts"
_LOG_TAIL_LINES = 40
_LOOP_TIME = re.compile(r"^Loop time of\s+(\S+)\s+on\s+(\d+)\s+procs\s+for\s+(\d+)\s+steps", re.M)


def _f(value: float) -> str:
    """A float as LIGGGHTS reads it back exactly (shortest round-trip repr)."""
    return repr(float(value))


class LiggghtsError(RuntimeError):
    """LIGGGHTS is missing, failed, timed out, or wrote output that cannot be parsed."""


@dataclass(frozen=True)
class LiggghtsContact:
    """Coefficients of one contact kind for ``model hooke/stiffness tangential history``.

    LIGGGHTS (``normal_model_hooke_stiffness.h``, ``tangential_model_history.h``) computes,
    with ``absolute_damping off`` and ``tangential_damping on``::

        Fn = kn * overlap + gamma_n * m_eff * v_approach
        xi += v_t * dt, projected onto the tangent plane;  Ft = -kt * xi
        if |Ft| > friction * |Fn|:  Ft scaled to friction * |Fn|, xi = -Ft / kt  (no dashpot)
        else:                       Ft -= gamma_t * m_eff * v_t

    with ``m_eff = m_i m_j / (m_i + m_j)`` between particles and ``m_eff = m_i`` against a wall.
    Our engine's dashpot is ``c = 2 beta sqrt(m_eff k) + gamma m_eff``; it equals LIGGGHTS's
    ``gamma_n m_eff`` exactly when ``beta = 0`` and ``gamma`` is the same, so pass our ``gamma``
    here (or fold a ``beta`` in for one known ``m_eff`` with :meth:`from_engine`). The engine's
    ``LinearContactModel`` equivalent is ``normal_stiffness=kn, shear_stiffness=kt,
    normal_damping_rate=gamma_n, shear_damping_rate=gamma_t, friction=friction,
    normal_spring="absolute", shear_dashpot="slip_cut"`` and ``normal_dashpot="no_tension"``
    if ``limit_force`` else ``"full"`` (remaining differences: docs/liggghts_contact_mapping.md).

    Attributes:
        kn_N_per_m: normal spring ``kn`` (``property/global kn``), N/m.
        kt_N_per_m: tangential spring ``kt`` (``property/global kt``), N/m.
        gamma_n_per_s: normal damping rate (``property/global gamman``), 1/s; force is
            ``gamma_n * m_eff * v_n``.
        gamma_t_per_s: tangential damping rate (``property/global gammat``), 1/s.
        friction: Coulomb coefficient ``mu`` (``property/global coefficientFriction``).
        tangential_damping: LIGGGHTS ``tangential_damping`` switch (default on).
        limit_force: LIGGGHTS ``limitForce``: clip an attractive total normal force to 0
            (default off, as in our engine).
        rolling_friction: mu_r of ``rolling_friction epsd2`` (``property/global
            coefficientRollingFriction``); 0: none. Our equivalent: ``rolling_friction=mu_r,
            rolling_model="epsd2"``.
        cohesion_energy_density: k_c of ``cohesion sjkr`` (``property/global
            cohesionEnergyDensity``), J/m^3; 0: none. Our equivalent:
            ``cohesion_energy_density=k_c``.
        tangential_reduce: sjkr's ``tangential_reduce``: the tangential and rolling models read
            the normal force less the cohesion (default off, in LIGGGHTS as here). Our
            equivalent: ``cohesion_reduces_friction``. Written only with cohesion.
    """

    kn_N_per_m: float
    kt_N_per_m: float
    gamma_n_per_s: float
    gamma_t_per_s: float
    friction: float
    tangential_damping: bool = True
    limit_force: bool = False
    rolling_friction: float = 0.0
    cohesion_energy_density: float = 0.0
    tangential_reduce: bool = False

    def __post_init__(self) -> None:
        if self.kn_N_per_m <= 0.0 or self.kt_N_per_m < 0.0:
            raise ValueError(f"need kn > 0 and kt >= 0, got {self.kn_N_per_m}, {self.kt_N_per_m}")
        if self.gamma_n_per_s < 0.0 or self.gamma_t_per_s < 0.0 or self.friction < 0.0:
            raise ValueError("damping rates and friction must be non-negative")
        if not (self.rolling_friction >= 0.0 and self.cohesion_energy_density >= 0.0):
            raise ValueError("rolling friction and cohesion energy density must be >= 0")

    @classmethod
    def from_engine(
        cls,
        kn_N_per_m: float,
        kt_N_per_m: float,
        friction: float,
        m_eff_kg: float,
        beta_n: float = 0.0,
        beta_t: float = 0.0,
        gamma_n_per_s: float = 0.0,
        gamma_t_per_s: float = 0.0,
    ) -> LiggghtsContact:
        """The LIGGGHTS coefficients equal to our ``c = 2 beta sqrt(m_eff k) + gamma m_eff``.

        A ``beta`` term is matched only for the given ``m_eff`` (exact for a monodisperse bed:
        ``m/2`` between particles, ``m`` against walls, so build one contact for each).
        """
        return cls(
            kn_N_per_m=kn_N_per_m,
            kt_N_per_m=kt_N_per_m,
            gamma_n_per_s=gamma_n_per_s + 2.0 * beta_n * math.sqrt(kn_N_per_m / m_eff_kg),
            gamma_t_per_s=gamma_t_per_s + 2.0 * beta_t * math.sqrt(kt_N_per_m / m_eff_kg),
            friction=friction,
        )

    def restitution(self, m_eff_kg: float) -> float:
        """Normal coefficient of restitution of a binary collision with effective mass m_eff."""
        zeta = self.gamma_n_per_s / (2.0 * math.sqrt(self.kn_N_per_m / m_eff_kg))
        if zeta >= 1.0:
            return 0.0
        return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))

    def model_keywords(self) -> str:
        """Model switches for ``pair_style gran`` and ``fix wall/gran`` (same for both)."""
        onoff = {True: "on", False: "off"}
        reduce = ""
        if self.cohesion_energy_density > 0.0:
            reduce = f" tangential_reduce {onoff[self.tangential_reduce]}"
        return (
            f"absolute_damping off tangential_damping {onoff[self.tangential_damping]} "
            f"limitForce {onoff[self.limit_force]}{reduce}"
        )


@dataclass(frozen=True)
class FlatBlade:
    """A zero-thickness rectangular blade in a y-z plane, pushed along +x at constant speed.

    Attributes:
        width_m: extent along y, m.
        height_m: extent along z, m (keep its top above the bed surface).
        bottom_z_m: z of the lower edge, m: the bed height minus the immersion depth.
        start_x_m: initial x of the blade plane, m. Start it on the x-low wall of the box,
            where it overlaps the bed no more than that wall does.
        centre_y_m: y of the blade's centre line, m.
        speed_m_per_s: constant speed along +x, m/s.
    """

    width_m: float
    height_m: float
    bottom_z_m: float
    start_x_m: float
    centre_y_m: float
    speed_m_per_s: float

    def __post_init__(self) -> None:
        if self.width_m <= 0.0 or self.height_m <= 0.0 or self.speed_m_per_s <= 0.0:
            raise ValueError("blade width, height and speed must be positive")

    def corners(self) -> NDArray[np.float64]:
        """``(4, 3)`` corners at the start, counter-clockwise seen from +x, m."""
        y0, y1 = self.centre_y_m - 0.5 * self.width_m, self.centre_y_m + 0.5 * self.width_m
        z0, z1 = self.bottom_z_m, self.bottom_z_m + self.height_m
        x = self.start_x_m
        return np.array([[x, y0, z0], [x, y1, z0], [x, y1, z1], [x, y0, z1]], dtype=float)


@dataclass(frozen=True)
class LiggghtsRun:
    """Outcome of one LIGGGHTS process.

    Attributes:
        returncode: exit status (0: success; failures raise :class:`LiggghtsError`).
        wall_time_s: sum over ``run`` commands of the log's "Loop time of" (s): the time in
            the time-stepping loops, without start-up, file reading and set-up.
        loop_times_s: each "Loop time of", in order (s).
        process_wall_time_s: wall time of the whole subprocess (s).
        log_text: the LIGGGHTS log.
        workdir: directory the deck ran in (dumps and force files are there).
    """

    returncode: int
    wall_time_s: float
    loop_times_s: tuple[float, ...]
    process_wall_time_s: float
    log_text: str
    workdir: Path


def write_data_file(
    path: str | os.PathLike[str],
    position: ArrayLike,
    radius: ArrayLike,
    density: ArrayLike,
    box_lo: ArrayLike,
    box_hi: ArrayLike,
    velocity: ArrayLike | None = None,
    angular_velocity: ArrayLike | None = None,
) -> Path:
    """Write a LAMMPS data file for ``atom_style sphere`` (read with ``read_data``).

    Atoms get ids ``1..N`` in input order and type :data:`PARTICLE_TYPE`; the file declares two
    atom types so walls can use :data:`WALL_TYPE`. Lines are ``id type diameter density x y z``.

    Args:
        path: file to write.
        position: ``(N, 3)`` centres, m; each must lie inside the box.
        radius: ``(N,)`` radii (or a scalar), m.
        density: particle density (scalar or ``(N,)``), kg/m^3.
        box_lo, box_hi: ``(3,)`` simulation box corners, m.
        velocity: optional ``(N, 3)`` velocities, m/s (a ``Velocities`` section).
        angular_velocity: optional ``(N, 3)`` angular velocities, rad/s.
    """
    x = np.asarray(position, dtype=float)
    n = len(x)
    r = np.broadcast_to(np.asarray(radius, dtype=float), (n,))
    rho = np.broadcast_to(np.asarray(density, dtype=float), (n,))
    lo, hi = np.asarray(box_lo, dtype=float), np.asarray(box_hi, dtype=float)
    if x.shape != (n, 3) or lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
        raise ValueError("need position (N, 3) and box corners (3,) with lo < hi")
    outside = np.flatnonzero(np.any((x < lo) | (x > hi), axis=1))
    if len(outside):
        raise ValueError(f"{len(outside)} centres outside the box, first index {outside[0]}")
    if np.any(r <= 0.0) or np.any(rho <= 0.0):
        raise ValueError("radius and density must be positive")
    lines = ["LAMMPS data file written by dragline_sim.peers.liggghts", ""]
    lines += [f"{n} atoms", "2 atom types", ""]
    lines += [f"{_f(lo[k])} {_f(hi[k])} {a}lo {a}hi" for k, a in enumerate("xyz")]
    lines += ["", "Atoms", ""]
    lines += [
        " ".join([str(i + 1), str(PARTICLE_TYPE), *map(_f, (2.0 * r[i], rho[i], *x[i]))])
        for i in range(n)
    ]
    if velocity is not None or angular_velocity is not None:
        v = np.zeros((n, 3)) if velocity is None else np.asarray(velocity, dtype=float)
        w = np.zeros((n, 3)) if angular_velocity is None else np.asarray(angular_velocity, float)
        if v.shape != (n, 3) or w.shape != (n, 3):
            raise ValueError("velocity and angular_velocity must have shape (N, 3)")
        lines += ["", "Velocities", ""]
        lines += [f"{i + 1} " + " ".join(_f(c) for c in (*v[i], *w[i])) for i in range(n)]
    out = Path(path)
    write_text(out, "\n".join(lines) + "\n")
    return out


def write_blade_stl(path: str | os.PathLike[str], blade: FlatBlade) -> Path:
    """Write the blade at its start position as an ASCII STL of two triangles."""
    c = blade.corners()
    facets = []
    for tri in ((0, 1, 2), (0, 2, 3)):
        vertices = "\n".join(f"      vertex {_f(p[0])} {_f(p[1])} {_f(p[2])}" for p in c[list(tri)])
        facets.append(f"  facet normal 1 0 0\n    outer loop\n{vertices}\n    endloop\n  endfacet")
    out = Path(path)
    write_text(out, "solid blade\n" + "\n".join(facets) + "\nendsolid blade\n")
    return out


def _header(
    data_file: str,
    contact: LiggghtsContact,
    wall_contact: LiggghtsContact,
    dt_s: float,
    gravity_m_per_s2: float,
    neighbor_skin_m: float,
    ranks: int,
) -> list[str]:
    if dt_s <= 0.0 or neighbor_skin_m <= 0.0 or ranks < 1:
        raise ValueError("need dt_s > 0, neighbor_skin_m > 0 and ranks >= 1")
    if contact.model_keywords() != wall_contact.model_keywords():
        raise ValueError("LIGGGHTS needs the same model switches for particles and walls")
    model = _model(contact, wall_contact)

    def pair_matrix(name: str, field: str) -> str:
        # 2 x 2 matrix over (particle, wall) types, row-major: 1-1, 1-2, 2-1, 2-2.
        pp, pw = _f(getattr(contact, field)), _f(getattr(wall_contact, field))
        return f"fix m_{name} all property/global {name} peratomtypepair 2 {pp} {pw} {pw} {pw}"

    lines = ["atom_style sphere", "atom_modify map array", "boundary f f f", "newton off"]
    lines += ["communicate single vel yes", "units si"]
    if ranks > 1:
        lines.append(f"processors {ranks} 1 1")
    lines += [f"read_data {data_file}", f"neighbor {_f(neighbor_skin_m)} bin"]
    lines += ["neigh_modify delay 0"]
    lines += [
        pair_matrix("kn", "kn_N_per_m"),
        pair_matrix("kt", "kt_N_per_m"),
        pair_matrix("gamman", "gamma_n_per_s"),
        pair_matrix("gammat", "gamma_t_per_s"),
        pair_matrix("coefficientFriction", "friction"),
    ]
    if "rolling_friction" in model:
        lines.append(pair_matrix("coefficientRollingFriction", "rolling_friction"))
    if "cohesion" in model:
        lines.append(pair_matrix("cohesionEnergyDensity", "cohesion_energy_density"))
    lines += [
        f"pair_style gran {model} {contact.model_keywords()}",
        "pair_coeff * *",
        f"timestep {_f(dt_s)}",
        f"fix gravity all gravity {_f(gravity_m_per_s2)} vector 0.0 0.0 -1.0",
    ]
    return lines


def _model(contact: LiggghtsContact, wall_contact: LiggghtsContact) -> str:
    """``model hooke/stiffness tangential history``, with ``cohesion sjkr`` and ``rolling_friction
    epsd2`` where either contact kind has them (a kind without gets coefficient 0)."""
    model = "model hooke/stiffness tangential history"
    if contact.cohesion_energy_density > 0.0 or wall_contact.cohesion_energy_density > 0.0:
        model += " cohesion sjkr"
    if contact.rolling_friction > 0.0 or wall_contact.rolling_friction > 0.0:
        model += " rolling_friction epsd2"
    return model


def _box_walls(
    box_lo: ArrayLike, box_hi: ArrayLike, contact: LiggghtsContact, model: str
) -> list[str]:
    lo, hi = np.asarray(box_lo, dtype=float), np.asarray(box_hi, dtype=float)
    planes = [("floor", "zplane", lo[2]), ("x_lo", "xplane", lo[0]), ("x_hi", "xplane", hi[0])]
    planes += [("y_lo", "yplane", lo[1]), ("y_hi", "yplane", hi[1])]
    return [
        f"fix wall_{name} all wall/gran {model} primitive type {WALL_TYPE} {plane} {_f(pos)} "
        f"{contact.model_keywords()}"
        for name, plane, pos in planes
    ]


def _dump(dump_id: str, every: int, file: str) -> list[str]:
    """``dump custom`` of ``id type x y z vx vy vz radius`` at full precision, sorted by id."""
    return [
        f"dump {dump_id} all custom {every} {file} id type x y z vx vy vz radius",
        f'dump_modify {dump_id} sort id format "%d %d' + " %.17g" * 7 + '"',
    ]


def _final_dump(file: str) -> list[str]:
    """Dump the state once, after the last run (a ``run 0`` writes the snapshot at set-up)."""
    return [*_dump("final", 1, file), "run 0"]


def settle_script(
    *,
    data_file: str,
    box_lo: ArrayLike,
    box_hi: ArrayLike,
    contact: LiggghtsContact,
    dt_s: float,
    steps: int,
    wall_contact: LiggghtsContact | None = None,
    gravity_m_per_s2: float = 9.81,
    neighbor_skin_m: float = 1e-3,
    thermo_every: int = 1000,
    dump_every: int | None = None,
    final_dump: str = "settled.dump",
    trajectory_dump: str = "trajectory.dump",
    ranks: int = 1,
) -> str:
    """Deck that settles the bed of ``data_file`` under gravity in a five-walled box.

    The floor (``z = box_lo[2]``) and the four sides (``x, y = box_lo, box_hi``) are
    ``fix wall/gran ... primitive`` planes of type :data:`WALL_TYPE`; the top is open (a
    particle leaving the box through it stops the run). ``nve/sphere`` integrates for
    ``steps`` steps of ``dt_s``; thermo prints translational (``ke``) and rotational
    (``c_rke``) kinetic energy (J) every ``thermo_every`` steps; the final state is dumped
    to ``final_dump`` (``id type x y z vx vy vz radius``, full precision, sorted by id) and,
    if ``dump_every`` is set, every ``dump_every`` steps to ``trajectory_dump``.

    The same deck on a settled bed is the benchmark: its first "Loop time of" is the stepping
    time (see :func:`particle_steps_per_s`). ``ranks`` must match :func:`run_liggghts`: ranks > 1
    splits the box along x only (``processors R 1 1``).
    """
    wall_contact = contact if wall_contact is None else wall_contact
    lines = _header(
        data_file, contact, wall_contact, dt_s, gravity_m_per_s2, neighbor_skin_m, ranks
    )
    lines += _box_walls(box_lo, box_hi, wall_contact, _model(contact, wall_contact))
    trajectory = _dump("trajectory", dump_every, trajectory_dump) if dump_every else []
    lines += ["fix integrate all nve/sphere", "compute rke all erotate/sphere"]
    lines += ["thermo_style custom step atoms ke c_rke", f"thermo {thermo_every}"]
    lines += ["thermo_modify norm no", *trajectory, f"run {int(steps)}", *_final_dump(final_dump)]
    return "\n".join(lines) + "\n"


def blade_script(
    *,
    data_file: str,
    box_lo: ArrayLike,
    box_hi: ArrayLike,
    contact: LiggghtsContact,
    blade: FlatBlade,
    dt_s: float,
    steps: int,
    force_every: int,
    wall_contact: LiggghtsContact | None = None,
    blade_stl: str = "blade.stl",
    force_file: str = "blade_force.txt",
    gravity_m_per_s2: float = 9.81,
    neighbor_skin_m: float = 1e-3,
    thermo_every: int = 1000,
    final_dump: str = "blade_final.dump",
    ranks: int = 1,
) -> str:
    """Deck that pushes ``blade`` along +x through the bed of ``data_file``.

    The blade is ``fix mesh/surface/stress file blade_stl type 2`` (write the STL into the
    working directory with :func:`write_blade_stl`), a ``fix wall/gran ... mesh`` with the
    ``wall_contact`` law, moved by ``fix move/mesh ... linear speed 0 0``. Every
    ``force_every`` steps one line ``time_s fx_N fy_N fz_N`` goes to ``force_file``: the force
    of the particles on the blade (``f_blade[1..3]``) averaged over those ``force_every``
    steps; a bed resisting the motion gives ``fx < 0``. Walls, gravity and output are as in
    :func:`settle_script`; make sure the blade stays inside the box for ``steps * dt_s``.
    """
    wall_contact = contact if wall_contact is None else wall_contact
    if force_every < 1:
        raise ValueError("force_every must be at least 1")
    travel = blade.speed_m_per_s * dt_s * steps
    if blade.start_x_m + travel > float(np.asarray(box_hi, dtype=float)[0]):
        raise ValueError(f"the blade would leave the box: it travels {travel} m")
    lines = _header(
        data_file, contact, wall_contact, dt_s, gravity_m_per_s2, neighbor_skin_m, ranks
    )
    model = _model(contact, wall_contact)
    lines += _box_walls(box_lo, box_hi, wall_contact, model)
    k = int(force_every)
    lines += [
        f"fix blade all mesh/surface/stress file {blade_stl} type {WALL_TYPE}",
        f"fix blade_wall all wall/gran {model} mesh n_meshes 1 meshes blade "
        f"{wall_contact.model_keywords()}",
        f"fix blade_move all move/mesh mesh blade linear {_f(blade.speed_m_per_s)} 0.0 0.0",
        "fix integrate all nve/sphere",
        f"fix blade_mean all ave/time 1 {k} {k} f_blade[1] f_blade[2] f_blade[3]",
        "variable blade_t equal time",
        *(f"variable blade_f{a} equal f_blade_mean[{i + 1}]" for i, a in enumerate("xyz")),
        f'fix blade_print all print {k} "${{blade_t}} ${{blade_fx}} ${{blade_fy}} ${{blade_fz}}" '
        f'file {force_file} screen no title "# time_s fx_N fy_N fz_N (mean of the last {k} steps)"',
        "compute rke all erotate/sphere",
        "thermo_style custom step atoms ke c_rke f_blade[1]",
        f"thermo {thermo_every}",
        "thermo_modify norm no",
        f"run {int(steps)}",
    ]
    lines += _final_dump(final_dump)
    return "\n".join(lines) + "\n"


def _log_tail(text: str, lines: int = _LOG_TAIL_LINES) -> str:
    return "\n".join(text.splitlines()[-lines:])


def run_liggghts(
    script_text: str,
    workdir: str | os.PathLike[str],
    ranks: int = 1,
    timeout_s: float = 3600.0,
    input_name: str = "in.liggghts",
) -> LiggghtsRun:
    """Run a deck with ``liggghts`` (``ranks > 1``: under ``mpirun``) inside ``workdir``.

    The deck is written to ``workdir/input_name``; the log goes to ``workdir/log.liggghts``
    and the screen output (log plus per-rank errors and mpirun's messages) to
    ``workdir/screen.liggghts``.
    For ``ranks > 1`` the command is ``mpirun --allow-run-as-root --oversubscribe -np R
    liggghts ...`` and the deck must say ``processors R 1 1`` (the scripts here do).

    Raises:
        LiggghtsError: ``liggghts`` or ``mpirun`` is not installed, the run exits non-zero or
            logs an ``ERROR``, or it outlives ``timeout_s`` (it is then killed); the message
            carries the tail of the log.
    """
    exe = shutil.which("liggghts")
    if exe is None:
        raise LiggghtsError(
            "liggghts not found on PATH; install it with `apt-get install liggghts`"
        )
    command = [exe, "-in", input_name, "-log", LOG_NAME]
    if ranks > 1:
        mpirun = shutil.which("mpirun")
        if mpirun is None:
            raise LiggghtsError("mpirun not found; install it with `apt-get install openmpi-bin`")
        command = [mpirun, "--allow-run-as-root", "--oversubscribe", "-np", str(ranks), *command]
    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    write_text(work / input_name, script_text)
    log_path = work / LOG_NAME
    log_path.unlink(missing_ok=True)
    start = time.perf_counter()
    proc = subprocess.Popen(
        command,
        cwd=work,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        errors="replace",  # LIGGGHTS's error path can print stray non-UTF-8 bytes
        start_new_session=True,  # its own process group, so a timeout can end mpirun's ranks
    )
    try:
        output, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        output, _ = proc.communicate()
        raise LiggghtsError(
            f"LIGGGHTS ran past {timeout_s} s in {work} and was killed; "
            f"output tail:\n{_log_tail(output)}"
        ) from None
    elapsed = time.perf_counter() - start
    write_text(work / SCREEN_NAME, output)
    log = log_path.read_text(errors="replace") if log_path.exists() else ""
    if proc.returncode != 0 or re.search(r"^ERROR", output, re.M):
        # The screen output holds the log plus messages that only reach the screen
        # ("ERROR on proc N" from one rank, mpirun's own report).
        raise LiggghtsError(
            f"LIGGGHTS failed (exit code {proc.returncode}) in {work}; "
            f"output tail:\n{_log_tail(output or log)}"
        )
    loops = tuple(float(m.group(1)) for m in _LOOP_TIME.finditer(log))
    return LiggghtsRun(proc.returncode, sum(loops), loops, elapsed, log, work)


def _last_snapshot(path: Path) -> str:
    """Text from the last ``ITEM: TIMESTEP`` on, without reading a long trajectory into memory."""
    marker = b"ITEM: TIMESTEP"
    with path.open("rb") as file:
        if path.stat().st_size > 0:
            with mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ) as data:
                start = data.rfind(marker)
                if start >= 0:
                    return data[start:].decode(errors="replace")
    raise LiggghtsError(f"{path}: no dump snapshot found")


def read_last_dump(
    path: str | os.PathLike[str],
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Last snapshot of a ``dump custom`` file with columns ``id x y z vx vy vz radius``.

    Returns:
        ``(ids (N,), position (N, 3) m, radius (N,) m, velocity (N, 3) m/s)``, sorted by id.

    Raises:
        LiggghtsError: no snapshot, a missing column, or a truncated last snapshot.
    """
    snap = _last_snapshot(Path(path)).splitlines()
    try:
        n = int(snap[snap.index("ITEM: NUMBER OF ATOMS") + 1])
        head = next(i for i, line in enumerate(snap) if line.startswith("ITEM: ATOMS"))
    except (ValueError, IndexError, StopIteration) as err:
        raise LiggghtsError(f"{path}: last snapshot has no atom count or ATOMS header") from err
    columns = snap[head].split()[2:]
    need = ["id", "x", "y", "z", "vx", "vy", "vz", "radius"]
    missing = [c for c in need if c not in columns]
    if missing:
        raise LiggghtsError(f"{path}: dump lacks columns {missing}; it has {columns}")
    rows = [line.split() for line in snap[head + 1 : head + 1 + n]]
    if len(rows) < n or any(len(row) != len(columns) for row in rows):
        raise LiggghtsError(f"{path}: last snapshot truncated: {len(rows)} of {n} atom lines")
    table = np.array(rows, dtype=float).reshape(n, len(columns))
    col = {name: table[:, columns.index(name)] for name in need}
    order = np.argsort(col["id"], kind="stable")
    ids = col["id"][order].astype(np.int64)
    position = np.stack([col["x"], col["y"], col["z"]], axis=1)[order]
    velocity = np.stack([col["vx"], col["vy"], col["vz"]], axis=1)[order]
    return ids, position, col["radius"][order], velocity


def read_blade_force(
    path: str | os.PathLike[str],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Time series written by :func:`blade_script`.

    Returns:
        ``(time_s (K,), force_N (K, 3))``: end of each averaging window and the mean force of
        the particles on the blade over it (fx < 0 resists motion along +x).
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
            table = np.loadtxt(path, comments="#", ndmin=2)
    except (OSError, ValueError) as err:
        raise LiggghtsError(f"{path}: cannot read blade force: {err}") from err
    if table.shape[0] == 0 or table.shape[1] != 4:
        raise LiggghtsError(f"{path}: expected rows 'time fx fy fz', got shape {table.shape}")
    return table[:, 0].copy(), table[:, 1:4].copy()


def particle_steps_per_s(n_particles: int, steps: int, loop_time_s: float) -> float:
    """Throughput: particles times steps divided by the loop time (s)."""
    if loop_time_s <= 0.0:
        raise ValueError(f"loop time must be positive, got {loop_time_s}")
    return n_particles * steps / loop_time_s
