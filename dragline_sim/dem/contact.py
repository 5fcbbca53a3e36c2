"""The linear contact model of Cundall and Strack, as PFC 5.0 implements it (thesis 3.7-3.22).

One small compiled function, :func:`linear_contact_force`, evaluates a single contact from its
geometry, relative velocity and history; the loops in :mod:`dragline_sim.dem.forces` apply it to
ball-ball and ball-facet contacts alike. The model's parameters travel to compiled code as a flat
float64 vector (see ``P_*`` indices) built by :meth:`LinearContactModel.as_array`.

Conventions (differ in sign from the thesis, see :mod:`dragline_sim.symbols`): ``overlap > 0`` in
contact; ``normal`` points from body 1 towards body 2; forces returned act on body 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from dragline_sim.errors import ConfigError

# --- indices into the parameter vector -------------------------------------------------------
P_EFFECTIVE_MODULUS = 0  # E* (Pa); used when P_STIFFNESS_FROM_MODULUS == 1
P_STIFFNESS_RATIO = 1  # k* (-)
P_NORMAL_STIFFNESS = 2  # k_n (N/m); used when P_STIFFNESS_FROM_MODULUS == 0
P_SHEAR_STIFFNESS = 3  # k_s (N/m)
P_FRICTION = 4  # mu (-); inf disables the Coulomb limit
P_NORMAL_DAMPING_RATIO = 5  # beta_n (-)
P_SHEAR_DAMPING_RATIO = 6  # beta_s (-)
P_NORMAL_DAMPING_RATE = 7  # gamma_n (1/s): adds gamma_n * m_c to the normal dashpot
P_SHEAR_DAMPING_RATE = 8  # gamma_s (1/s)
P_STIFFNESS_FROM_MODULUS = 9  # 1: k from E*, k* by 3.19-3.22; 0: constant k_n, k_s
P_INCREMENTAL_NORMAL = 10  # 1: incremental normal spring, 0: absolute (3.12)
P_NO_TENSION_NORMAL_DASHPOT = 11  # 1: "no-tension normal", 0: "full normal" (3.13)
P_SLIP_CUT_SHEAR_DASHPOT = 12  # 1: "slip-cut", 0: "full shear" (3.13)
P_FRICTION_ON_TOTAL_NORMAL = 13  # 1: Coulomb limit mu |F_n^l + F_n^d| (LIGGGHTS); 0: mu F_n^l
P_ROLLING_FRICTION = 14  # mu_r (-): rolling moment limit mu_r R_r F_n^l; 0 = no rolling resistance
P_ROLLING_DAMPING_RATIO = 15  # eta_r (-): rolling dashpot as a fraction of critical
P_ROLLING_STIFFNESS_FACTOR = 16  # k_r = factor k_n mu_r^2 R_r^2 (2.25 in 3-D, Ai et al. 2011)
P_SURFACE_ENERGY = 17  # Gamma (J/m^2): cohesion, a JKR pull-off attraction 1.5 pi Gamma R*
N_PARAMS = 18

# --- contact history: one row per contact, float64 columns -----------------------------------
HISTORY_FIELDS = (
    "shear_x", "shear_y", "shear_z", "normal_force", "overlap",
    "dashpot_x", "dashpot_y", "dashpot_z",
)  # fmt: skip
H_SHEAR = 0  # 0..2: linear shear force on body 1 (N)
H_NORMAL_FORCE = 3  # linear normal force magnitude (N), for the incremental normal spring
H_OVERLAP = 4  # overlap at the previous step (m); negative = gap; NaN = no previous step
H_DASHPOT = 5  # 5..7: dashpot force on body 1 at the last step (N), for the work integral
N_HISTORY = 8

# --- rolling-resistance history: one row per contact, kept beside the contact history so
# that models without rolling resistance touch no extra memory (see rolling_resistance) ----
ROLLING_FIELDS = ("spring_x", "spring_y", "spring_z", "dashpot_x", "dashpot_y", "dashpot_z")
R_SPRING = 0  # 0..2: rolling spring moment on body 1 (N m)
R_DASHPOT = 3  # 3..5: rolling dashpot moment on body 1 at the last step (N m)
N_ROLLING = 6
ROLLING_STIFFNESS_FACTOR_3D = 2.25  # Ai et al. (2011), eq. 13, for 3-D assemblies


def new_history(n: int) -> np.ndarray:
    """An empty history table of ``n`` contacts, shape (n, N_HISTORY)."""
    history = np.zeros((n, N_HISTORY))
    history[:, H_OVERLAP] = np.nan
    return history


@dataclass(frozen=True)
class LinearContactModel:
    """Parameters of the linear model for one kind of contact (ball-ball or ball-facet).

    Stiffness is given either as ``effective_modulus`` (E*, Pa) with ``stiffness_ratio`` (k*),
    so that k_n = A E*/L and k_s = k_n/k* with A, L per eq. 3.21-3.22; or directly as
    ``normal_stiffness``/``shear_stiffness`` (N/m), as LIGGGHTS's ``hooke/stiffness`` does.
    Dashpot coefficient: c = 2 beta sqrt(m_c k) + gamma m_c (beta: critical-damping ratio;
    gamma: damping rate in 1/s, to match codes that scale damping by mass). The Coulomb limit
    acts on the linear normal force as in PFC (eq. 3.12), or on the total normal force with
    ``friction_limit="total"``, as LIGGGHTS's ``tangential history`` model does.
    """

    effective_modulus: float | None = None
    stiffness_ratio: float = 1.0
    normal_stiffness: float | None = None
    shear_stiffness: float | None = None
    friction: float = 0.5
    normal_damping_ratio: float = 0.0
    shear_damping_ratio: float = 0.0
    normal_damping_rate: float = 0.0
    shear_damping_rate: float = 0.0
    normal_spring: str = "absolute"  # "absolute" | "incremental"
    normal_dashpot: str = "full"  # "full" | "no_tension"
    shear_dashpot: str = "full"  # "full" | "slip_cut"
    friction_limit: str = "linear"  # "linear": mu F_n^l (PFC, eq. 3.12) | "total": mu |F_n|
    rolling_friction: float = 0.0  # mu_r: type-C rolling resistance (Ai et al. 2011); 0 = off
    rolling_damping_ratio: float = 0.0  # eta_r: rolling dashpot, fraction of critical
    rolling_stiffness_factor: float = ROLLING_STIFFNESS_FACTOR_3D
    surface_energy: float = 0.0  # Gamma (J/m^2): cohesion (pull_off_force); 0 = none

    def __post_init__(self) -> None:
        by_modulus = self.effective_modulus is not None
        by_stiffness = self.normal_stiffness is not None
        if by_modulus == by_stiffness:
            raise ConfigError(
                "give either effective_modulus (E*, Pa) or normal_stiffness (k_n, N/m), not "
                f"both or neither (got E*={self.effective_modulus}, k_n={self.normal_stiffness})"
            )
        positive = {"stiffness_ratio": self.stiffness_ratio}
        if by_modulus:
            positive["effective_modulus"] = self.effective_modulus
        else:
            positive["normal_stiffness"] = self.normal_stiffness
            if self.shear_stiffness is not None and self.shear_stiffness < 0:
                raise ConfigError(f"shear_stiffness must be >= 0, got {self.shear_stiffness}")
        for name, value in positive.items():
            if not (value > 0 and math.isfinite(value)):
                raise ConfigError(f"{name} must be positive and finite, got {value}")
        if not self.friction >= 0:
            raise ConfigError(f"friction must be >= 0 (inf for no limit), got {self.friction}")
        for name in ("normal_damping_ratio", "shear_damping_ratio"):
            value = getattr(self, name)
            if not 0 <= value < 1:
                raise ConfigError(f"{name} must be in [0, 1), got {value}")
        if not (self.rolling_friction >= 0 and math.isfinite(self.rolling_friction)):
            raise ConfigError(
                f"rolling_friction must be >= 0 and finite, got {self.rolling_friction}"
            )
        if not 0 <= self.rolling_damping_ratio < 1:
            raise ConfigError(
                f"rolling_damping_ratio must be in [0, 1), got {self.rolling_damping_ratio}"
            )
        if not (self.rolling_stiffness_factor > 0 and math.isfinite(self.rolling_stiffness_factor)):
            raise ConfigError(
                f"rolling_stiffness_factor must be positive, got {self.rolling_stiffness_factor}"
            )
        if not (self.surface_energy >= 0 and math.isfinite(self.surface_energy)):
            raise ConfigError(
                f"surface_energy (cohesion, J/m^2) must be >= 0 and finite, got "
                f"{self.surface_energy}"
            )
        for name in ("normal_damping_rate", "shear_damping_rate"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)}")
        choices = {
            "normal_spring": ("absolute", "incremental"),
            "normal_dashpot": ("full", "no_tension"),
            "shear_dashpot": ("full", "slip_cut"),
            "friction_limit": ("linear", "total"),
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ConfigError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")

    @classmethod
    def from_config(cls, config: dict) -> LinearContactModel:
        """Build from a TOML table; unknown keys are an error (typos must not pass silently)."""
        known = set(cls.__dataclass_fields__)
        unknown = set(config) - known
        if unknown:
            raise ConfigError(f"unknown contact keys {sorted(unknown)}; valid: {sorted(known)}")
        return cls(**config)

    def as_array(self) -> np.ndarray:
        """The parameter vector read by compiled code, shape (N_PARAMS,)."""
        p = np.zeros(N_PARAMS)
        by_modulus = self.effective_modulus is not None
        p[P_STIFFNESS_FROM_MODULUS] = 1.0 if by_modulus else 0.0
        p[P_EFFECTIVE_MODULUS] = self.effective_modulus if by_modulus else 0.0
        p[P_STIFFNESS_RATIO] = self.stiffness_ratio
        if not by_modulus:
            p[P_NORMAL_STIFFNESS] = self.normal_stiffness
            ks = self.shear_stiffness
            p[P_SHEAR_STIFFNESS] = (
                self.normal_stiffness / self.stiffness_ratio if ks is None else ks
            )
        p[P_FRICTION] = self.friction
        p[P_NORMAL_DAMPING_RATIO] = self.normal_damping_ratio
        p[P_SHEAR_DAMPING_RATIO] = self.shear_damping_ratio
        p[P_NORMAL_DAMPING_RATE] = self.normal_damping_rate
        p[P_SHEAR_DAMPING_RATE] = self.shear_damping_rate
        p[P_INCREMENTAL_NORMAL] = 1.0 if self.normal_spring == "incremental" else 0.0
        p[P_NO_TENSION_NORMAL_DASHPOT] = 1.0 if self.normal_dashpot == "no_tension" else 0.0
        p[P_SLIP_CUT_SHEAR_DASHPOT] = 1.0 if self.shear_dashpot == "slip_cut" else 0.0
        p[P_FRICTION_ON_TOTAL_NORMAL] = 1.0 if self.friction_limit == "total" else 0.0
        p[P_ROLLING_FRICTION] = self.rolling_friction
        p[P_ROLLING_DAMPING_RATIO] = self.rolling_damping_ratio
        p[P_ROLLING_STIFFNESS_FACTOR] = self.rolling_stiffness_factor
        p[P_SURFACE_ENERGY] = self.surface_energy
        return p

    @property
    def has_cohesion(self) -> bool:
        return self.surface_energy > 0.0

    def pull_off_force(self, radius_1: float, radius_2: float | None = None) -> float:
        """JKR pull-off force 1.5 pi Gamma R* (N), R* = R1 R2/(R1 + R2), or R1 on a facet."""
        r = radius_1 if radius_2 is None else radius_1 * radius_2 / (radius_1 + radius_2)
        return 1.5 * math.pi * self.surface_energy * r

    @property
    def has_rolling_resistance(self) -> bool:
        return self.rolling_friction > 0.0

    def self_stiffness(self, radius: np.ndarray, facet: bool = False) -> np.ndarray:
        """Largest of (k_n, k_s) (N/m) per ball (N,) against an equal ball, or against a facet."""
        radius = np.asarray(radius, dtype=float)
        if self.effective_modulus is None:
            ks = self.shear_stiffness
            ks = self.normal_stiffness / self.stiffness_ratio if ks is None else ks
            return np.full(radius.shape, max(self.normal_stiffness, ks))
        length = radius if facet else 2.0 * radius
        kn = math.pi * radius**2 * self.effective_modulus / length
        return kn * max(1.0, 1.0 / self.stiffness_ratio)

    def stiffness(self, radius_1: float, radius_2: float | None = None) -> tuple[float, float]:
        """(k_n, k_s) in N/m for a ball-ball contact, or ball-facet when ``radius_2`` is None."""
        r2 = math.inf if radius_2 is None else radius_2
        kn, ks = contact_stiffness(self.as_array(), radius_1, r2)
        return float(kn), float(ks)


@njit(cache=True, inline="always")
def params_tuple(params: np.ndarray) -> tuple:
    """The parameter vector as a tuple: compiled loops read it from registers, since the
    compiler cannot prove that an array is not overwritten by the loop's own stores."""
    return (
        params[0], params[1], params[2], params[3], params[4], params[5], params[6],
        params[7], params[8], params[9], params[10], params[11], params[12], params[13],
        params[14], params[15], params[16], params[17],
    )  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def contact_stiffness(params: np.ndarray, radius_1: float, radius_2: float) -> tuple:
    """(k_n, k_s) for a contact. ``radius_2 = inf`` marks a ball-facet contact.

    Eq. 3.19-3.22: A = pi r^2 with r = min(R1, R2) (ball-ball) or R1 (ball-facet);
    L = R1 + R2 (ball-ball) or R1 (ball-facet); k_n = A E*/L; k_s = k_n/k*.
    """
    if params[P_STIFFNESS_FROM_MODULUS] == 0.0:
        return params[P_NORMAL_STIFFNESS], params[P_SHEAR_STIFFNESS]
    if math.isinf(radius_2):
        r = radius_1
        length = radius_1
    else:
        r = min(radius_1, radius_2)
        length = radius_1 + radius_2
    kn = math.pi * r * r * params[P_EFFECTIVE_MODULUS] / length
    return kn, kn / params[P_STIFFNESS_RATIO]


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def contact_mass(mass_1: float, mass_2: float) -> float:
    """m_c of eq. 3.14. ``mass_2 = inf`` marks a ball-facet contact (m_c = m1).

    The thesis prints m1/(m1+m2) for ball-ball, which is dimensionless; the physically correct
    reduced mass m1 m2/(m1+m2) is used here (it gives the analytic restitution of a pair).
    """
    if math.isinf(mass_2):
        return mass_1
    return mass_1 * mass_2 / (mass_1 + mass_2)


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def linear_contact_force(
    overlap: float,
    nx: float,
    ny: float,
    nz: float,
    vx: float,
    vy: float,
    vz: float,
    radius_1: float,
    radius_2: float,
    mass_1: float,
    mass_2: float,
    params: np.ndarray,
    history: np.ndarray,
    row: int,
    dt: float,
) -> tuple:
    """One contact of the linear model; updates row ``row`` of ``history`` (M, N_HISTORY).

    overlap: R1 + R2 - distance (m), > 0 in contact; (nx, ny, nz): unit normal from body 1 to
    body 2; (vx, vy, vz): velocity of body 2 relative to body 1 at the contact point (m/s);
    radius_2 / mass_2 = inf for a facet; dt: time step (s).

    Returns (fx, fy, fz, slip_work, dashpot_work): the total contact force on body 1 (N) and
    this step's increments of slip (3.16-3.17) and dashpot (3.18) work (J, >= 0). The spring
    energy stored in the contact (eq. 3.15) follows from the history row alone and is computed
    when asked (:func:`spring_energy`), not every step.

    Two points of bookkeeping go beyond the thesis's equations, so that the energy balance
    closes: dashpot work is integrated with the trapezoidal rule over the step (the mean of the
    last and the current dashpot force times the relative displacement), as velocity Verlet
    applies forces; and when a contact opens with a loaded shear spring (possible only without
    a friction limit), the released spring energy is counted as slip work.
    """
    previous_overlap = history[row, H_OVERLAP]
    history[row, H_OVERLAP] = overlap
    if overlap <= 0.0:
        released = 0.0
        sx, sy, sz = history[row, H_SHEAR], history[row, H_SHEAR + 1], history[row, H_SHEAR + 2]
        if sx != 0.0 or sy != 0.0 or sz != 0.0:
            kn, ks = contact_stiffness(params, radius_1, radius_2)
            if ks > 0.0:
                released = 0.5 * (sx * sx + sy * sy + sz * sz) / ks
        for f in range(H_SHEAR, H_SHEAR + 3):
            history[row, f] = 0.0
        for f in range(H_DASHPOT, H_DASHPOT + 3):
            history[row, f] = 0.0
        history[row, H_NORMAL_FORCE] = 0.0
        return 0.0, 0.0, 0.0, released, 0.0

    kn, ks = contact_stiffness(params, radius_1, radius_2)
    mc = contact_mass(mass_1, mass_2)

    # Eq. 3.11: when the contact formed during this step, only the part alpha of the step's
    # relative motion happened in contact.
    alpha = 1.0
    if previous_overlap < 0.0:
        alpha = overlap / (overlap - previous_overlap)
    elif math.isnan(previous_overlap):
        previous_overlap = 0.0

    # Normal and tangential parts of the relative velocity; approach speed is positive.
    vn_rel = vx * nx + vy * ny + vz * nz
    approach_speed = -vn_rel
    tx = vx - vn_rel * nx
    ty = vy - vn_rel * ny
    tz = vz - vn_rel * nz

    # Linear normal force magnitude (compressive >= 0), eq. 3.12.
    if params[P_INCREMENTAL_NORMAL] != 0.0:
        fn_linear = history[row, H_NORMAL_FORCE] + kn * alpha * (overlap - previous_overlap)
        fn_linear = max(fn_linear, 0.0)
        history[row, H_NORMAL_FORCE] = fn_linear
    else:
        fn_linear = kn * overlap

    # Shear spring: rotate the old force into the current tangent plane keeping its magnitude,
    # then add the increment k_s * (alpha * relative tangential displacement).
    sx = history[row, H_SHEAR]
    sy = history[row, H_SHEAR + 1]
    sz = history[row, H_SHEAR + 2]
    old_mag2 = sx * sx + sy * sy + sz * sz
    if old_mag2 > 0.0:
        s_dot_n = sx * nx + sy * ny + sz * nz
        sx -= s_dot_n * nx
        sy -= s_dot_n * ny
        sz -= s_dot_n * nz
        new_mag2 = sx * sx + sy * sy + sz * sz
        if new_mag2 > 0.0:
            scale = math.sqrt(old_mag2 / new_mag2)
            sx *= scale
            sy *= scale
            sz *= scale
    old_sx, old_sy, old_sz = sx, sy, sz
    dsx = alpha * tx * dt
    dsy = alpha * ty * dt
    dsz = alpha * tz * dt
    sx += ks * dsx
    sy += ks * dsy
    sz += ks * dsz
    trial2 = sx * sx + sy * sy + sz * sz
    # Normal dashpot, eq. 3.13 (needed first when friction acts on the total normal force).
    cn = params[P_NORMAL_DAMPING_RATE] * mc
    if params[P_NORMAL_DAMPING_RATIO] != 0.0:
        cn += 2.0 * params[P_NORMAL_DAMPING_RATIO] * math.sqrt(mc * kn)
    fn_dashpot = cn * approach_speed
    if params[P_NO_TENSION_NORMAL_DASHPOT] != 0.0:
        fn_dashpot = max(fn_dashpot, -fn_linear)
    if params[P_FRICTION_ON_TOTAL_NORMAL] != 0.0:
        slip_limit = params[P_FRICTION] * abs(fn_linear + fn_dashpot)
    else:  # eq. 3.12: F_s^mu = mu |F_n^l|
        slip_limit = params[P_FRICTION] * fn_linear
    sliding = trial2 > slip_limit * slip_limit
    slip_work = 0.0
    if sliding:
        scale = slip_limit / math.sqrt(trial2)
        sx *= scale
        sy *= scale
        sz *= scale
        # Eq. 3.16-3.17: the part of the increment that was not taken up by the spring slipped.
        if ks > 0.0:
            slip_x = dsx - (sx - old_sx) / ks
            slip_y = dsy - (sy - old_sy) / ks
            slip_z = dsz - (sz - old_sz) / ks
            slip_work = 0.5 * (
                (old_sx + sx) * slip_x + (old_sy + sy) * slip_y + (old_sz + sz) * slip_z
            )
    history[row, H_SHEAR] = sx
    history[row, H_SHEAR + 1] = sy
    history[row, H_SHEAR + 2] = sz

    # Shear dashpot, eq. 3.13.
    cs = params[P_SHEAR_DAMPING_RATE] * mc
    if params[P_SHEAR_DAMPING_RATIO] != 0.0:
        cs += 2.0 * params[P_SHEAR_DAMPING_RATIO] * math.sqrt(mc * ks)
    if sliding and params[P_SLIP_CUT_SHEAR_DASHPOT] != 0.0:
        cs = 0.0
    # dashpot force on body 1 now, and its work over the step by the trapezoidal rule
    dx = -fn_dashpot * nx + cs * tx
    dy = -fn_dashpot * ny + cs * ty
    dz = -fn_dashpot * nz + cs * tz
    dashpot_work = (
        0.5
        * dt
        * (
            (dx + history[row, H_DASHPOT]) * vx
            + (dy + history[row, H_DASHPOT + 1]) * vy
            + (dz + history[row, H_DASHPOT + 2]) * vz
        )
    )
    history[row, H_DASHPOT] = dx
    history[row, H_DASHPOT + 1] = dy
    history[row, H_DASHPOT + 2] = dz

    fx = -fn_linear * nx + sx + dx
    fy = -fn_linear * ny + sy + dy
    fz = -fn_linear * nz + sz + dz
    return fx, fy, fz, slip_work, dashpot_work


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def spring_energy(
    params: np.ndarray, history: np.ndarray, row: int, radius_1: float, radius_2: float
) -> float:
    """Energy (J) stored in the springs of contact ``row`` after its last force evaluation
    (eq. 3.15): F_n^l^2 / 2 k_n + |F_s^l|^2 / 2 k_s; 0 for a pair not in contact."""
    overlap = history[row, H_OVERLAP]
    if not overlap > 0.0:  # apart, or never evaluated (NaN)
        return 0.0
    kn, ks = contact_stiffness(params, radius_1, radius_2)
    if params[P_INCREMENTAL_NORMAL] != 0.0:
        fn_linear = history[row, H_NORMAL_FORCE]
    else:
        fn_linear = kn * overlap
    energy = 0.5 * fn_linear * fn_linear / kn
    if ks > 0.0:
        sx, sy, sz = history[row, H_SHEAR], history[row, H_SHEAR + 1], history[row, H_SHEAR + 2]
        energy += 0.5 * (sx * sx + sy * sy + sz * sz) / ks
    return energy


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def linear_normal_force(params, history, row: int, radius_1: float, radius_2: float) -> float:
    """F_n^l (N, >= 0) of contact ``row`` at its last force evaluation; 0 when apart."""
    overlap = history[row, H_OVERLAP]
    if not overlap > 0.0:
        return 0.0
    if params[P_INCREMENTAL_NORMAL] != 0.0:
        return history[row, H_NORMAL_FORCE]
    kn, _ = contact_stiffness(params, radius_1, radius_2)
    return kn * overlap


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def rolling_spring_energy(params, kn: float, rolling_radius: float, rolling, row: int) -> float:
    """Energy (J) in the rolling spring of contact ``row``: |M^k|^2 / 2 k_r."""
    mu_r = params[P_ROLLING_FRICTION]
    kr = params[P_ROLLING_STIFFNESS_FACTOR] * kn * (mu_r * rolling_radius) ** 2
    if not kr > 0.0:
        return 0.0
    mx, my, mz = rolling[row, R_SPRING], rolling[row, R_SPRING + 1], rolling[row, R_SPRING + 2]
    return 0.5 * (mx * mx + my * my + mz * mz) / kr


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def rolling_resistance(
    fn_linear: float,
    nx: float,
    ny: float,
    nz: float,
    wx: float,
    wy: float,
    wz: float,
    kn: float,
    rolling_radius: float,
    rolling_inertia: float,
    params: np.ndarray,
    rolling: np.ndarray,
    row: int,
    dt: float,
) -> tuple:
    """The type-C (elastic-plastic spring-dashpot) rolling resistance of Ai et al. (2011) for
    one contact; updates row ``row`` of ``rolling`` (M, N_ROLLING).

    fn_linear: linear normal force (N, >= 0; 0 when apart: the row is cleared); (nx, ny, nz):
    unit normal; (wx, wy, wz): angular velocity of body 1 relative to body 2 (rad/s), whose
    part about the normal (twisting) is left free; kn: normal stiffness (N/m);
    rolling_radius R_r = R1 R2/(R1 + R2) (R1 against a facet); rolling_inertia I_r (kg m^2).

    Spring: M^k += -k_r dtheta_r with k_r = factor k_n mu_r^2 R_r^2, capped at the full
    mobilisation moment M_m = mu_r R_r F_n^l (eq. 11-14). Dashpot: M^d = -eta_r 2 sqrt(I_r k_r)
    omega_r while the spring is below the cap, none at full mobilisation (f = 0, eq. 16).
    One addition to Ai et al.: the dashpot is shrunk so that |M^k + M^d| never exceeds M_m
    (the rolling moment is a normal force off-centre by at most mu_r R_r). Without it, the
    first step of a contact that forms with a fast relative spin (the spring still empty)
    brakes with the full dashpot, which for a rolling sphere is a thousand times M_m.

    Returns (mx, my, mz, plastic_work, dashpot_work): the moment on body 1 (N m; body 2 takes
    minus it) and this step's dissipation (J, >= 0), booked like the shear spring's slip
    and dashpot work so that the energy balance still closes.
    """
    mu_r = params[P_ROLLING_FRICTION]
    kr = params[P_ROLLING_STIFFNESS_FACTOR] * kn * (mu_r * rolling_radius) ** 2
    if not fn_linear > 0.0:  # apart: a spring still loaded releases its energy (as slip)
        released = rolling_spring_energy(params, kn, rolling_radius, rolling, row)
        for f in range(N_ROLLING):
            rolling[row, f] = 0.0
        return 0.0, 0.0, 0.0, released, 0.0
    # relative rolling: the part of the relative spin about axes in the contact plane
    wn = wx * nx + wy * ny + wz * nz
    rx, ry, rz = wx - wn * nx, wy - wn * ny, wz - wn * nz
    # last step's spring moment, turned into the current contact plane keeping its size
    mx, my, mz = rolling[row, R_SPRING], rolling[row, R_SPRING + 1], rolling[row, R_SPRING + 2]
    old2 = mx * mx + my * my + mz * mz
    if old2 > 0.0:
        mn = mx * nx + my * ny + mz * nz
        mx, my, mz = mx - mn * nx, my - mn * ny, mz - mn * nz
        new2 = mx * mx + my * my + mz * mz
        if new2 > 0.0:
            s = math.sqrt(old2 / new2)
            mx, my, mz = mx * s, my * s, mz * s
    old_x, old_y, old_z = mx, my, mz
    dthx, dthy, dthz = rx * dt, ry * dt, rz * dt
    mx -= kr * dthx
    my -= kr * dthy
    mz -= kr * dthz
    limit = mu_r * rolling_radius * fn_linear
    trial2 = mx * mx + my * my + mz * mz
    plastic_work = 0.0
    mobilised = trial2 > limit * limit
    if mobilised:
        s = limit / math.sqrt(trial2)
        mx, my, mz = mx * s, my * s, mz * s
        # the part of the rotation the spring did not take up turned plastically
        px = dthx + (mx - old_x) / kr
        py = dthy + (my - old_y) / kr
        pz = dthz + (mz - old_z) / kr
        plastic_work = -0.5 * ((old_x + mx) * px + (old_y + my) * py + (old_z + mz) * pz)
    rolling[row, R_SPRING] = mx
    rolling[row, R_SPRING + 1] = my
    rolling[row, R_SPRING + 2] = mz
    cr = 0.0
    if not mobilised and params[P_ROLLING_DAMPING_RATIO] != 0.0:
        cr = 2.0 * params[P_ROLLING_DAMPING_RATIO] * math.sqrt(rolling_inertia * kr)
    dx, dy, dz = -cr * rx, -cr * ry, -cr * rz
    d2 = dx * dx + dy * dy + dz * dz
    if d2 > 0.0:
        # cap the total at the mobilisation moment: shrink the dashpot (keeping its direction,
        # so it still dissipates) to the root s of |M^k + s M^d| = M_m in [0, 1]
        md = mx * dx + my * dy + mz * dz
        m2 = mx * mx + my * my + mz * mz
        if m2 + 2.0 * md + d2 > limit * limit:
            s = (-md + math.sqrt(max(md * md - d2 * (m2 - limit * limit), 0.0))) / d2
            dx, dy, dz = dx * s, dy * s, dz * s
    dashpot_work = (
        -0.5
        * dt
        * (
            (dx + rolling[row, R_DASHPOT]) * rx
            + (dy + rolling[row, R_DASHPOT + 1]) * ry
            + (dz + rolling[row, R_DASHPOT + 2]) * rz
        )
    )
    rolling[row, R_DASHPOT] = dx
    rolling[row, R_DASHPOT + 1] = dy
    rolling[row, R_DASHPOT + 2] = dz
    return mx + dx, my + dy, mz + dz, plastic_work, dashpot_work


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def cohesion_force(params, overlap: float, effective_radius: float) -> float:
    """Attraction (N, >= 0) of a contact with cohesion: the JKR pull-off force
    F_c = 1.5 pi Gamma R* (Johnson, Kendall & Roberts 1971) while the bodies overlap, none
    once apart. Added to the linear model's normal force it makes F_c the force needed to
    pull the contact open, as in JKR, with an equilibrium overlap F_c / k_n under no load.
    Its potential, -F_c overlap, is part of the strain energy (:func:`cohesion_energy`)."""
    if not overlap > 0.0:
        return 0.0
    return 1.5 * math.pi * params[P_SURFACE_ENERGY] * effective_radius


@njit(cache=True, inline="always", error_model="numpy", fastmath={"contract", "arcp", "nsz"})
def cohesion_energy(params, overlap: float, effective_radius: float) -> float:
    """Potential (J, <= 0) of the cohesive attraction at ``overlap``: -F_c overlap."""
    return -cohesion_force(params, overlap, effective_radius) * max(overlap, 0.0)
