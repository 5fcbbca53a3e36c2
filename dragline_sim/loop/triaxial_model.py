"""``triaxial_friction``: mu_f of virtual triaxial tests at the DEM micro-parameters a
calibration gave, against confining pressure (or averaged over the virtual tests' pressures
where a measurement gives none), with effects rerun in the DEM (a grid kept resumably beside
the dataset).

Every grid point is a sweep task keyed by a digest of everything it was made with: its
parameters, the whole triaxial protocol (:class:`~dragline_sim.triaxial.settings.
TriaxialSettings` as a dict), the seed, the particle count and the simulator's code version
(:func:`dragline_sim.provenance.code_version`). The task's params hold the same settings, so
each record says how it was made. A record made by other code or with other settings has
another key: it is never reused, the point is recomputed, and the model counts such stale
records (:attr:`TriaxialFrictionModel.cache`).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from dragline_sim.errors import ConfigError
from dragline_sim.loop.model import Effect, LoopModel, Parameter, need_setting
from dragline_sim.provenance import code_version, settings_key

log = logging.getLogger(__name__)

PRESSURE = "confining_pressure_pa"
#: TriaxialSettings fields a grid point sets from its own parameters, not from the protocol
POINT_FIELDS = ("particle_count", "rolling_friction")
ROLLING_DAMPING_RATIO = 0.3  # eta_r with rolling resistance on (none without)


def triaxial_grid_point(
    effective_modulus_pa: float,
    friction: float,
    stiffness_ratio: float,
    rolling_friction: float,
    pressures_pa: list[float],
    particle_count: int,
    seed: int = 0,
    protocol: dict | None = None,
    code_version: str = "",
) -> dict:
    """One DEM parameter point of the triaxial model's grid: mu_f at each pressure.

    protocol: every other :class:`TriaxialSettings` field (plain JSON values) the tests run
    with; code_version: the simulator's code version the task was keyed by (recorded in the
    task's params; the code run is the code this process imported).
    """
    from dragline_sim.triaxial.experiment import run_triaxial_point

    result = run_triaxial_point(
        effective_modulus_pa,
        friction,
        stiffness_ratio,
        pressures_pa,
        seed,
        particle_count=particle_count,
        rolling_friction=rolling_friction,
        **(protocol or {}),
    )
    return {
        "pressures_pa": [t["pressure_pa"] for t in result["tests"]],
        "friction_coefficient": [t["friction_coefficient"] for t in result["tests"]],
        "youngs_modulus_pa": [t["youngs_modulus_pa"] for t in result["tests"]],
        "wall_time_s": result["wall_time_s"],
    }


def point_protocol(rolling_friction: float) -> dict:
    """The triaxial protocol of a grid point: the current TriaxialSettings defaults as plain
    JSON values, with rolling damping on where rolling resistance is, less the fields the
    point passes itself (:data:`POINT_FIELDS`)."""
    from dragline_sim.triaxial.settings import TriaxialSettings

    damping = ROLLING_DAMPING_RATIO if rolling_friction > 0 else 0.0
    settings = TriaxialSettings(rolling_damping_ratio=damping).to_dict()
    return {k: v for k, v in settings.items() if k not in POINT_FIELDS}


def grid_task_key(params: dict) -> str:
    """``mu=...,mu_r=...,settings=<digest of all params>``: readable, and unique to the
    settings and code version the point is made with."""
    return (
        f"mu={params['friction']:g},mu_r={params['rolling_friction']:g},"
        f"settings={settings_key(params)}"
    )


class TriaxialFrictionModel(LoopModel):
    """The friction coefficient mu_f (eq. 3.26) of virtual triaxial tests at the DEM
    micro-parameters the calibration model gave. The DEM runs a grid (``rolling_grid`` at the
    given contact friction, ``friction_grid`` without rolling resistance) at each of
    ``pressures_pa``, kept resumably in ``results`` beside the dataset; an effect's prediction
    is the grid interpolated linearly in its parameter and in pressure.

    The ``confining_pressure_pa`` condition is optional: a dataset without it (a measured mu_f
    whose sources give no pressure, e.g. Table 3.3's) is predicted by the mean mu_f of the
    virtual tests over ``pressures_pa``, as a calibration compares a property averaged over
    its tests with the reported one.

    ``grid_point``: the function that runs one grid point (default :func:`triaxial_grid_point`,
    looked up when the model is built, so a test may monkeypatch this module's name).
    """

    name = "triaxial_friction"
    description = (
        "mu_f of virtual triaxial tests (1 specimen, DEM spheres) at the calibrated E*, mu and "
        "k*, against confining pressure (the mean over the tests' pressures where a row gives "
        "none)"
    )

    def __init__(
        self,
        config: dict,
        source_dir: Path = Path("."),
        progress: bool = True,
        grid_point=None,
    ):
        from dragline_sim.sweep import Task, load_results, run_sweep

        self.e_star = float(need_setting(config, "effective_modulus_pa", self.name))
        self.friction = float(need_setting(config, "friction", self.name))
        self.k_star = float(config.get("stiffness_ratio", 1.0))
        pressures = [float(p) for p in need_setting(config, "pressures_pa", self.name)]
        if not pressures:
            raise ConfigError(f"model {self.name}: pressures_pa needs at least one pressure")
        self.rolling_grid = sorted({0.0, *(float(v) for v in config.get("rolling_grid", []))})
        self.friction_grid = sorted(
            {self.friction, *(float(v) for v in config.get("friction_grid", []))}
        )
        count = int(config.get("particle_count", 500))
        seed = int(config.get("seed", 0))
        results = Path(need_setting(config, "results", self.name))
        results = results if results.is_absolute() else source_dir / results
        import dragline_sim.triaxial.experiment  # noqa: F401  (the code the version digests)

        version = code_version()
        base = {
            "effective_modulus_pa": self.e_star,
            "stiffness_ratio": self.k_star,
            "pressures_pa": pressures,
            "particle_count": count,
            "seed": seed,
            "code_version": version,
        }
        points = {("rolling", m): {**base, "friction": self.friction, "rolling_friction": m}
                  for m in self.rolling_grid}  # fmt: skip
        points.update({("friction", f): {**base, "friction": f, "rolling_friction": 0.0}
                       for f in self.friction_grid})  # fmt: skip
        tasks_by_key = {}
        for params in points.values():
            params["protocol"] = point_protocol(params["rolling_friction"])
            task = Task(grid_task_key(params), params)
            tasks_by_key[task.key] = task
        self.keys = {(p["friction"], p["rolling_friction"]): grid_task_key(p)
                     for p in points.values()}  # fmt: skip
        cached = {r["key"] for r in load_results(results)} if results.exists() else set()
        stale = cached - set(tasks_by_key)
        reused = cached & set(tasks_by_key)
        if stale:
            log.warning(
                "%s: %d cached DEM record(s) were made with other settings or another code "
                "version and are not used; %d of %d grid points are reused, the rest recomputed",
                results, len(stale), len(reused), len(tasks_by_key),
            )  # fmt: skip
        records = run_sweep(
            grid_point or triaxial_grid_point, list(tasks_by_key.values()), results, workers=1,
            threads_per_task=1, progress=progress, description="triaxial grid",
        )  # fmt: skip
        by_key = {r["key"]: r["result"] for r in records if r.get("result")}
        missing = [key for key in tasks_by_key if key not in by_key]
        if missing:
            raise ConfigError(f"model {self.name}: DEM grid points failed: {missing} ({results})")
        self.cache = {
            "results": str(results),
            "code_version": version,
            "grid_points": len(tasks_by_key),
            "records_reused": len(reused),
            "records_computed": len(tasks_by_key) - len(reused),
            "stale_records_not_used": len(stale),
        }
        self.pressures = np.array(pressures)

        def table(pairs):
            return np.array([by_key[self.keys[(f, m)]]["friction_coefficient"] for f, m in pairs])

        self.rolling_table = table([(self.friction, m) for m in self.rolling_grid])
        self.friction_table = table([(f, 0.0) for f in self.friction_grid])
        self.effects = (
            Effect(
                "rolling_resistance",
                "the grains resist rolling (angular, interlocking particles that spheres lack): "
                "type-C rolling resistance of coefficient mu_r",
                (Parameter("rolling_friction", 0.0, 0.0, max(self.rolling_grid)),),
            ),
            Effect(
                "contact_friction",
                "the contacts are rougher than calibrated: a higher sliding friction mu",
                (Parameter("friction", self.friction, self.friction, max(self.friction_grid)),),
            ),
        )

    def _by_pressure(self, grid, table, value) -> np.ndarray:
        """mu_f (one per pressure of the grid) interpolated linearly at ``value``."""
        return np.array([np.interp(value, grid, table[:, k]) for k in range(table.shape[1])])

    def combinable(self, effects):
        """One effect at a time: the DEM grid varies one parameter from the calibrated point."""
        return len(effects) <= 1

    def extra_figures(self, params_before, params_after, effects):
        """How the DEM grid was obtained: its results file, code version, and how many
        records were reused, computed, or stale (made otherwise) and not used."""
        return {"dem_grid": dict(self.cache), "pressures_pa": self.pressures.tolist()}

    def predict(self, conditions, params, effects):
        effect = effects[0] if effects else None
        if effect == "rolling_resistance":
            mu_f = self._by_pressure(
                self.rolling_grid, self.rolling_table, params["rolling_friction"]
            )
        elif effect == "contact_friction":
            mu_f = self._by_pressure(self.friction_grid, self.friction_table, params["friction"])
        else:
            mu_f = self._by_pressure(self.rolling_grid, self.rolling_table, 0.0)
        if PRESSURE in conditions:
            return np.interp(np.asarray(conditions[PRESSURE], float), self.pressures, mu_f)
        # no pressure given: the mean over the virtual tests' pressures, for every row
        rows = len(next(iter(conditions.values()))) if conditions else 1
        return np.full(rows, float(np.mean(mu_f)))
