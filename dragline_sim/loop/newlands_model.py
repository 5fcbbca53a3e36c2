"""``newlands_payload``: the bucket-fill model's payload against bulk density, from the runs of a
validation report (``docs/reports/newlands/figures.json``: a line through the simulated
payloads, the DEM's own density dependence), with effects the residuals of the Newlands field
payloads could call for."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dragline_sim.errors import ConfigError
from dragline_sim.loop.model import (
    Effect,
    LoopModel,
    Parameter,
    as_effects,
    need_columns,
    need_setting,
)


class NewlandsPayloadModel(LoopModel):
    name = "newlands_payload"
    description = (
        "payload (t) of the bucket-fill model against bulk density: the least-squares line "
        "through the payloads of its validation runs"
    )
    REFERENCE_DENSITY = 1900.0  # kg/m^3, the pivot of the density-dependent effect

    def __init__(self, config: dict, source_dir: Path = Path(".")) -> None:
        path = Path(need_setting(config, "simulation_report", self.name))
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

    def extra_figures(self, params_before, params_after, effects):
        """The thesis's Table 3.6 score of the simulated payloads (mean |payload - field
        fit| / mean field fit, %), as run and with the chosen effect applied to them."""
        from dragline_sim.bucket.validation import THESIS_WEIGHTED_ERROR_PCT, weighted_error_pct

        density, payload = self.simulated[:, 0], self.simulated[:, 1]
        after = self._apply(density, payload, params_after, effects)
        return {
            "thesis_weighted_error_pct_before": weighted_error_pct(density, payload),
            "thesis_weighted_error_pct_after": weighted_error_pct(density, after),
            "thesis_weighted_error_pct_of_pfc": THESIS_WEIGHTED_ERROR_PCT,
            "simulated_runs": len(density),
        }

    def _apply(self, rho, payload, params, effects):
        """The payload with the effects applied: the gains multiply, the offset adds last."""
        effects = as_effects(effects)
        if "heaped_capacity" in effects:
            payload = payload * (1.0 + params["capacity_gain"])
        if "density_dependent_fill" in effects:
            a = params["fill_slope_per_kg_per_m3"]
            payload = payload * (1.0 + a * (rho - self.REFERENCE_DENSITY))
        if "payload_offset" in effects:
            payload = payload + params["payload_offset_t"]
        return payload

    def predict(self, conditions, params, effects):
        need_columns(conditions, ("bulk_density_kg_per_m3",), self.name)
        rho = np.asarray(conditions["bulk_density_kg_per_m3"], float)
        return self._apply(rho, np.polyval(self.line, rho), params, effects)


