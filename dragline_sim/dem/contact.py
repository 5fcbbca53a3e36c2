"""The linear contact model of Cundall and Strack, as PFC 5.0 implements it (thesis 3.7-3.22).

:class:`LinearContactModel` holds one kind of contact's parameters, as a user gives them. It
splits them into choices, which select the pieces of the compiled law (``model.choices``,
composed by :func:`dragline_sim.dem.law.compose_law`), and numbers, which the law reads
at run time by name (``model.parameters()``). The pieces themselves live in
:mod:`dragline_sim.dem.pieces` and :mod:`dragline_sim.dem.effects`; the loops that apply a
law to ball-ball and ball-facet contacts in :mod:`dragline_sim.dem.forces`.

Conventions (differ in sign from the thesis, see :mod:`dragline_sim.symbols`): ``overlap > 0`` in
contact; ``normal`` points from body 1 towards body 2; forces returned act on body 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dragline_sim.dem.history import (  # noqa: F401  (re-exported: the history's names)
    CONTACT_HISTORY,
    H_DASHPOT,
    H_NORMAL_FORCE,
    H_OVERLAP,
    H_SHEAR,
    N_HISTORY,
    N_ROLLING,
    R_DASHPOT,
    R_SPRING,
    ROLLING_HISTORY,
)
from dragline_sim.dem.pieces import ContactParameters
from dragline_sim.errors import ConfigError

# --- contact history, named by the pieces that keep its slots (dragline_sim.dem.history)
HISTORY_FIELDS = tuple(CONTACT_HISTORY.names)
ROLLING_FIELDS = tuple(ROLLING_HISTORY.names)
ROLLING_STIFFNESS_FACTOR_3D = 2.25  # Ai et al. (2011), eq. 13, for 3-D assemblies


@dataclass(frozen=True)
class LawChoices:
    """Which pieces a law is made of: compile-time, one compiled law per distinct set
    (:func:`dragline_sim.dem.law.compose_law`; the tables of :mod:`dragline_sim.dem.pieces`
    map each choice to its piece)."""

    stiffness: str = "modulus"  # k from E*, k* (3.19-3.22) | "constant" k_n, k_s
    normal_spring: str = "absolute"  # eq. 3.12 absolute | "incremental"
    normal_dashpot: str = "full"  # eq. 3.13 "full" | "no_tension"
    shear_dashpot: str = "full"  # eq. 3.13 "full" | "slip_cut"
    friction_limit: str = "linear"  # mu F_n^l (PFC, 3.12) | "total": mu |F_n^l + F_n^d|
    rolling: str = "none"  # | "type_c" (Ai et al. 2011) | "epsd2" (LIGGGHTS's form)
    cohesion: str = "none"  # | "jkr" pull-off attraction | "sjkr" on the contact area
    cohesion_reduces_friction: bool = False  # the attraction counts in friction_limit "total"

    @property
    def key(self) -> str:
        """A short name of the configuration, e.g. ``modulus-absolute-full-full-linear``."""
        parts = [self.stiffness, self.normal_spring, self.normal_dashpot, self.shear_dashpot,
                 self.friction_limit]  # fmt: skip
        parts += [_EFFECT_KEYS[self.rolling], _EFFECT_KEYS[self.cohesion]]
        parts += ["reduced"] if self.cohesion_reduces_friction else []
        return "-".join(part for part in parts if part)


# the key names of the effects (type C and JKR keep the names they had when they were the only
# forms, so the laws' cache entries and run digests stay the same)
_EFFECT_KEYS = {"none": "", "type_c": "rolling", "epsd2": "rolling_epsd2", "jkr": "cohesion",
                "sjkr": "cohesion_sjkr"}  # fmt: skip
ROLLING_MODELS = ("type_c", "epsd2")


def new_history(n: int) -> np.ndarray:
    """An empty history table of ``n`` contacts, shape (n, N_HISTORY) (overlap NaN: new)."""
    return CONTACT_HISTORY.new(n)


@dataclass(frozen=True)
class LinearContactModel:
    """Parameters of the linear model for one kind of contact (ball-ball or ball-facet).

    Stiffness is given either as ``effective_modulus`` (E*, Pa) with ``stiffness_ratio`` (k*),
    so that k_n = A E*/L and k_s = k_n/k* with A, L per eq. 3.21-3.22; or directly as
    ``normal_stiffness``/``shear_stiffness`` (N/m), as LIGGGHTS's ``hooke/stiffness`` does.
    Dashpot coefficient: c = 2 beta sqrt(m_c k) + gamma m_c (beta: critical-damping ratio;
    gamma: damping rate in 1/s, to match codes that scale damping by mass). The Coulomb limit
    acts on the linear normal force as in PFC (eq. 3.12), or on the total normal force with
    ``friction_limit="total"``, as LIGGGHTS's ``tangential history`` model does. With cohesion,
    LIGGGHTS's total leaves the attraction out unless ``tangential_reduce on``; ours too unless
    ``cohesion_reduces_friction`` (then the total limit and epsd2's cap are on the normal force
    less the attraction).

    Rolling resistance (``rolling_friction`` mu_r > 0) takes one of two forms
    (``rolling_model``): ``"type_c"`` (Ai et al. 2011: k_r = ``rolling_stiffness_factor`` k_n
    mu_r^2 R*^2, limit mu_r R* F_n^l, dashpot ``rolling_damping_ratio``) or ``"epsd2"``
    (LIGGGHTS's ``rolling_friction epsd2``: k_r = k_s R*^2, limit mu_r R* |F_n| on the total
    normal force, no dashpot). Cohesion: ``surface_energy`` Gamma (J/m^2) gives the JKR
    pull-off force 1.5 pi Gamma R*; ``cohesion_energy_density`` k_c (J/m^3) gives LIGGGHTS's
    ``cohesion sjkr``, k_c times the contact area; one or the other.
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
    rolling_stiffness_factor: float = ROLLING_STIFFNESS_FACTOR_3D  # type C only
    rolling_model: str = "type_c"  # "type_c" | "epsd2" (LIGGGHTS's form)
    surface_energy: float = 0.0  # Gamma (J/m^2): JKR cohesion (pull_off_force); 0 = none
    cohesion_energy_density: float = 0.0  # k_c (J/m^3): contact-area (SJKR) cohesion; 0 = none
    cohesion_reduces_friction: bool = False  # LIGGGHTS's tangential_reduce (default off there)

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
        if not (self.cohesion_energy_density >= 0 and math.isfinite(self.cohesion_energy_density)):
            raise ConfigError(
                f"cohesion_energy_density (SJKR cohesion, J/m^3) must be >= 0 and finite, got "
                f"{self.cohesion_energy_density}"
            )
        if self.surface_energy > 0 and self.cohesion_energy_density > 0:
            raise ConfigError(
                "give one form of cohesion: surface_energy (JKR, J/m^2) or "
                "cohesion_energy_density (SJKR, J/m^3), not both"
            )
        if self.rolling_model not in ROLLING_MODELS:
            raise ConfigError(
                f"rolling_model must be one of {ROLLING_MODELS}, got {self.rolling_model!r}"
            )
        if self.rolling_model == "epsd2" and self.rolling_damping_ratio != 0:
            raise ConfigError(
                "rolling_model 'epsd2' has no rolling dashpot (LIGGGHTS's epsd2 has none): "
                f"rolling_damping_ratio must be 0, got {self.rolling_damping_ratio}"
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

    @property
    def choices(self) -> LawChoices:
        """The pieces this model's law is made of (compile-time: one compiled law each)."""
        return LawChoices(
            stiffness="modulus" if self.effective_modulus is not None else "constant",
            normal_spring=self.normal_spring,
            normal_dashpot=self.normal_dashpot,
            shear_dashpot=self.shear_dashpot,
            friction_limit=self.friction_limit,
            rolling=self.rolling_model if self.has_rolling_resistance else "none",
            cohesion=self.cohesion_form,
            cohesion_reduces_friction=bool(self.cohesion_reduces_friction)
            and self.has_cohesion,
        )

    def parameters(self) -> ContactParameters:
        """The numbers the compiled law reads (run-time: changing them recompiles nothing)."""
        by_modulus = self.effective_modulus is not None
        kn = 0.0 if by_modulus else float(self.normal_stiffness)
        ks = self.shear_stiffness
        if by_modulus:
            ks = 0.0
        elif ks is None:
            ks = self.normal_stiffness / self.stiffness_ratio
        return ContactParameters(
            effective_modulus=float(self.effective_modulus) if by_modulus else 0.0,
            stiffness_ratio=float(self.stiffness_ratio),
            normal_stiffness=kn,
            shear_stiffness=float(ks),
            friction=float(self.friction),
            normal_damping_ratio=float(self.normal_damping_ratio),
            shear_damping_ratio=float(self.shear_damping_ratio),
            normal_damping_rate=float(self.normal_damping_rate),
            shear_damping_rate=float(self.shear_damping_rate),
            rolling_friction=float(self.rolling_friction),
            rolling_damping_ratio=float(self.rolling_damping_ratio),
            rolling_stiffness_factor=float(self.rolling_stiffness_factor),
            surface_energy=float(self.surface_energy),
            cohesion_energy_density=float(self.cohesion_energy_density),
        )

    @property
    def has_cohesion(self) -> bool:
        return self.cohesion_form != "none"

    @property
    def cohesion_form(self) -> str:
        """"jkr", "sjkr" or "none" (the law's choice)."""
        if self.surface_energy > 0.0:
            return "jkr"
        return "sjkr" if self.cohesion_energy_density > 0.0 else "none"

    def pull_off_force(self, radius_1: float, radius_2: float | None = None) -> float:
        """JKR pull-off force 1.5 pi Gamma R* (N), R* = R1 R2/(R1 + R2), or R1 on a facet
        (0 for SJKR cohesion, which lets go as the overlap closes)."""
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
        """(k_n, k_s) in N/m for a ball-ball contact, or ball-facet when ``radius_2`` is None
        (eq. 3.19-3.22, as :func:`~dragline_sim.dem.pieces.stiffness_from_modulus`)."""
        p = self.parameters()
        if self.effective_modulus is None:
            return p.normal_stiffness, p.shear_stiffness
        if radius_2 is None:
            r = length = float(radius_1)
        else:
            r = min(radius_1, radius_2)
            length = radius_1 + radius_2
        kn = math.pi * r * r * p.effective_modulus / length
        return float(kn), float(kn / p.stiffness_ratio)
