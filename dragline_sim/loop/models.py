"""The models the loop knows, by the name a dataset's ``[model]`` table gives.

- ``stereo_ranging``: the thesis's two-camera range (eq. 4.18) from box columns and tilt
  readings, with the rig errors of :mod:`dragline_perception.ranging.rig_errors` as effects.
- ``newlands_payload``: the bucket-fill model's payload against bulk density, from the runs
  of a validation report (``docs/reports/newlands/figures.json``: a line through the
  simulated payloads, the DEM's own density dependence), with effects the residuals of the
  Newlands field payloads could call for.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dragline_sim.errors import ConfigError
from dragline_sim.loop.dataset import MeasuredDataset
from dragline_sim.loop.model import Effect, LoopModel, Parameter


def _need(config: dict, key: str, model: str):
    if key not in config:
        raise ConfigError(f"model {model} needs {key!r} in the dataset's [model] table")
    return config[key]


def _need_columns(conditions: dict, names: tuple[str, ...], model: str) -> None:
    missing = [n for n in names if n not in conditions]
    if missing:
        raise ConfigError(f"model {model} reads condition column(s) {missing}; declare them")


class StereoRangingModel(LoopModel):
    name = "stereo_ranging"
    description = (
        "range of each matched object by eq. 4.18 from the box centre columns and the tilt "
        "readings of a rig of nominal baseline and intrinsics"
    )
    COLUMNS = ("left_u_px", "right_u_px", "left_tilt_rad", "right_tilt_rad")

    def __init__(self, config: dict) -> None:
        self.baseline_m = float(_need(config, "baseline_m", self.name))
        self.fx_px = float(_need(config, "fx_px", self.name))
        self.cx_px = float(_need(config, "cx_px", self.name))
        if not (self.baseline_m > 0 and self.fx_px > 0):
            raise ConfigError(f"model {self.name}: baseline_m and fx_px must be positive")
        b = self.baseline_m
        self.effects = (
            Effect(
                "tilt_bias",
                "both tilt sensors read off by the same constant (true tilt = reading + bias: "
                "a zero error common to the rig, e.g. its reference level)",
                (Parameter("tilt_bias_rad", 0.0, -0.05, 0.05, "rad"),),
            ),
            Effect(
                "tilt_bias_difference",
                "the left sensor reads d/2 low and the right d/2 high (true tilts = readings "
                "+ d/2 and - d/2): a relative zero error between the two sensors",
                (Parameter("tilt_bias_difference_rad", 0.0, -0.05, 0.05, "rad"),),
            ),
            Effect(
                "tilt_scale",
                "both tilt sensors have a gain error (true tilt = reading (1 + error))",
                (Parameter("tilt_scale_error", 0.0, -0.02, 0.02),),
            ),
            Effect(
                "baseline_error",
                "the cameras are not the nominal baseline apart",
                (Parameter("baseline_error_m", 0.0, -0.2 * b, 0.2 * b, "m"),),
            ),
            Effect(
                "lens_distortion",
                "one radial distortion term on the bearing (x_true = x (1 + k1 x^2))",
                (Parameter("radial_distortion_k1", 0.0, -0.5, 0.5),),
            ),
            Effect(
                "mounting_offset",
                "the cameras sit ahead of the line the ranges were surveyed from",
                (Parameter("forward_offset_m", 0.0, -10.0, 10.0, "m"),),
            ),
        )

    def predict(self, conditions, params, effect):
        from dragline_perception.ranging.rig_errors import RigErrors, ranges

        _need_columns(conditions, self.COLUMNS, self.name)
        common = params.get("tilt_bias_rad", 0.0)
        half = 0.5 * params.get("tilt_bias_difference_rad", 0.0)
        names = set(RigErrors.__dataclass_fields__)
        values = {k: float(v) for k, v in params.items() if k in names}
        values["left_tilt_bias_rad"] = common + half
        values["right_tilt_bias_rad"] = common - half
        errors = RigErrors(**values)
        return ranges(
            conditions["left_u_px"],
            conditions["right_u_px"],
            conditions["left_tilt_rad"],
            conditions["right_tilt_rad"],
            baseline_m=self.baseline_m,
            fx_px=self.fx_px,
            cx_px=self.cx_px,
            errors=errors,
        )


class NewlandsPayloadModel(LoopModel):
    name = "newlands_payload"
    description = (
        "payload (t) of the bucket-fill model against bulk density: the least-squares line "
        "through the payloads of its validation runs"
    )
    REFERENCE_DENSITY = 1900.0  # kg/m^3, the pivot of the density-dependent effect

    def __init__(self, config: dict, source_dir: Path = Path(".")) -> None:
        path = Path(_need(config, "simulation_report", self.name))
        path = path if path.is_absolute() else source_dir / path
        try:  # the runs table of a `dragline bucket validate` report
            runs = json.loads(path.read_text())["runs"]
            density = np.array([r["density_kg_per_m3"] for r in runs], float)
            payload = np.array([r["payload_t"] for r in runs], float)
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ConfigError(
                f"model {self.name}: cannot read the runs (density_kg_per_m3, payload_t) of "
                f"{path}: {err!r}"
            ) from err
        if len(runs) < 2 or np.ptp(density) == 0:
            raise ConfigError(f"model {self.name}: {path} needs runs at two densities or more")
        self.line = np.polyfit(density, payload, 1)
        self.simulated = np.column_stack([density, payload])
        self.source = path
        self.effects = (
            Effect(
                "heaped_capacity",
                "the field bucket carries a fixed fraction more (or less) than the model's "
                "struck-full bucket of loose material: a heaped load, a larger bucket (the "
                "thesis's text quotes 47 m^3 beside Table 3.5's 42.8 m^3), or material "
                "compacted in the bucket",
                (Parameter("capacity_gain", 0.0, -0.5, 1.0),),
            ),
            Effect(
                "density_dependent_fill",
                "the fill factor changes with density (denser overburden, less swell or "
                "finer fragmentation): payload x (1 + a (rho - 1900))",
                (Parameter("fill_slope_per_kg_per_m3", 0.0, -0.01, 0.01, "m^3/kg"),),
            ),
            Effect(
                "payload_offset",
                "a constant added to every field payload (e.g. a tare error of the weighing)",
                (Parameter("payload_offset_t", 0.0, -100.0, 100.0, "t"),),
            ),
        )

    def extra_figures(self, params_before, params_after, effect):
        """The thesis's Table 3.6 score of the simulated payloads (mean |payload - field
        fit| / mean field fit, %), as run and with the chosen effect applied to them."""
        from dragline_sim.bucket.validation import THESIS_WEIGHTED_ERROR_PCT, weighted_error_pct

        density, payload = self.simulated[:, 0], self.simulated[:, 1]
        after = self._apply(density, payload, params_after, effect)
        return {
            "thesis_weighted_error_pct_before": weighted_error_pct(density, payload),
            "thesis_weighted_error_pct_after": weighted_error_pct(density, after),
            "thesis_weighted_error_pct_of_pfc": THESIS_WEIGHTED_ERROR_PCT,
            "simulated_runs": len(density),
        }

    def _apply(self, rho, payload, params, effect):
        if effect == "heaped_capacity":
            return payload * (1.0 + params["capacity_gain"])
        if effect == "density_dependent_fill":
            a = params["fill_slope_per_kg_per_m3"]
            return payload * (1.0 + a * (rho - self.REFERENCE_DENSITY))
        if effect == "payload_offset":
            return payload + params["payload_offset_t"]
        return payload

    def predict(self, conditions, params, effect):
        _need_columns(conditions, ("bulk_density_kg_per_m3",), self.name)
        rho = np.asarray(conditions["bulk_density_kg_per_m3"], float)
        return self._apply(rho, np.polyval(self.line, rho), params, effect)


def triaxial_grid_point(
    effective_modulus_pa: float,
    friction: float,
    stiffness_ratio: float,
    rolling_friction: float,
    pressures_pa: list[float],
    particle_count: int,
    seed: int = 0,
) -> dict:
    """One DEM parameter point of the triaxial model's grid: mu_f at each pressure."""
    from dragline_sim.triaxial.experiment import run_triaxial_point

    result = run_triaxial_point(
        effective_modulus_pa,
        friction,
        stiffness_ratio,
        pressures_pa,
        seed,
        particle_count=particle_count,
        rolling_friction=rolling_friction,
        rolling_damping_ratio=0.3 if rolling_friction > 0 else 0.0,
    )
    return {
        "pressures_pa": [t["pressure_pa"] for t in result["tests"]],
        "friction_coefficient": [t["friction_coefficient"] for t in result["tests"]],
        "youngs_modulus_pa": [t["youngs_modulus_pa"] for t in result["tests"]],
        "wall_time_s": result["wall_time_s"],
    }


class TriaxialFrictionModel(LoopModel):
    """The friction coefficient mu_f (eq. 3.26) of virtual triaxial tests at the DEM
    micro-parameters the calibration model gave, against confining pressure. The DEM runs a
    grid (``rolling_grid`` at the given contact friction, ``friction_grid`` without rolling
    resistance), kept resumably in ``results`` beside the dataset; an effect's prediction is
    the grid interpolated linearly in its parameter and in pressure."""

    name = "triaxial_friction"
    description = (
        "mu_f of virtual triaxial tests (1 specimen, DEM spheres) at the calibrated E*, mu and "
        "k*, against confining pressure"
    )

    def __init__(self, config: dict, source_dir: Path = Path("."), progress: bool = True):
        from dragline_sim.sweep import Task, run_sweep

        self.e_star = float(_need(config, "effective_modulus_pa", self.name))
        self.friction = float(_need(config, "friction", self.name))
        self.k_star = float(config.get("stiffness_ratio", 1.0))
        pressures = [float(p) for p in _need(config, "pressures_pa", self.name)]
        self.rolling_grid = sorted({0.0, *(float(v) for v in config.get("rolling_grid", []))})
        self.friction_grid = sorted(
            {self.friction, *(float(v) for v in config.get("friction_grid", []))}
        )
        count = int(config.get("particle_count", 500))
        results = Path(_need(config, "results", self.name))
        results = results if results.is_absolute() else source_dir / results
        base = {
            "effective_modulus_pa": self.e_star,
            "stiffness_ratio": self.k_star,
            "pressures_pa": pressures,
            "particle_count": count,
        }
        points = {("rolling", m): {**base, "friction": self.friction, "rolling_friction": m}
                  for m in self.rolling_grid}  # fmt: skip
        points.update({("friction", f): {**base, "friction": f, "rolling_friction": 0.0}
                       for f in self.friction_grid})  # fmt: skip
        unique = {json.dumps(v, sort_keys=True): v for v in points.values()}
        tasks = [
            Task(f"mu={v['friction']:g},mu_r={v['rolling_friction']:g}", v) for v in unique.values()
        ]
        records = run_sweep(
            triaxial_grid_point, tasks, results, workers=1, threads_per_task=1,
            progress=progress, description="triaxial grid",
        )  # fmt: skip
        by_key = {r["key"]: r["result"] for r in records if r.get("result")}
        missing = [t.key for t in tasks if t.key not in by_key]
        if missing:
            raise ConfigError(f"model {self.name}: DEM grid points failed: {missing} ({results})")
        self.pressures = np.array(pressures)

        def table(pairs):
            return np.array(
                [by_key[f"mu={f:g},mu_r={m:g}"]["friction_coefficient"] for f, m in pairs]
            )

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

    def _at(self, grid, table, value, pressure):
        by_pressure = np.array([np.interp(value, grid, table[:, k]) for k in range(table.shape[1])])
        return np.interp(pressure, self.pressures, by_pressure)

    def predict(self, conditions, params, effect):
        _need_columns(conditions, ("confining_pressure_pa",), self.name)
        p = np.asarray(conditions["confining_pressure_pa"], float)
        if effect == "rolling_resistance":
            return self._at(self.rolling_grid, self.rolling_table, params["rolling_friction"], p)
        if effect == "contact_friction":
            return self._at(self.friction_grid, self.friction_table, params["friction"], p)
        return self._at(self.rolling_grid, self.rolling_table, 0.0, p)


MODELS = {
    "stereo_ranging": StereoRangingModel,
    "newlands_payload": NewlandsPayloadModel,
    "triaxial_friction": TriaxialFrictionModel,
}


def model_for(dataset: MeasuredDataset) -> LoopModel:
    """The model a dataset names, built from its ``[model]`` settings."""
    if dataset.model not in MODELS:
        raise ConfigError(
            f"dataset {dataset.name}: unknown model {dataset.model!r}; known: {sorted(MODELS)}"
        )
    cls = MODELS[dataset.model]
    if cls in (NewlandsPayloadModel, TriaxialFrictionModel):
        source = dataset.source.parent if dataset.source else Path(".")
        return cls(dataset.model_config, source)
    return cls(dataset.model_config)
