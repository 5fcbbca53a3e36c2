"""The models the loop knows, by the name a dataset's ``[model]`` table gives.

- ``stereo_ranging``: the thesis's two-camera range (eq. 4.18) from box columns and tilt
  readings, with the rig errors of :mod:`dragline_perception.ranging.rig_errors` as effects.
- ``newlands_payload``: the bucket-fill model's payload against bulk density, from the runs
  of a validation report (``docs/reports/newlands/figures.json``: a line through the
  simulated payloads, the DEM's own density dependence), with effects the residuals of the
  Newlands field payloads could call for.
"""

from __future__ import annotations

from pathlib import Path

from dragline_sim.errors import ConfigError
from dragline_sim.loop.dataset import MeasuredDataset
from dragline_sim.loop.model import LoopModel
from dragline_sim.loop.newlands_model import NewlandsPayloadModel
from dragline_sim.loop.stereo_model import StereoRangingModel
from dragline_sim.loop.triaxial_model import TriaxialFrictionModel, triaxial_grid_point

__all__ = [
    "MODELS",
    "NewlandsPayloadModel",
    "StereoRangingModel",
    "TriaxialFrictionModel",
    "model_for",
    "triaxial_grid_point",
]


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
    if cls is StereoRangingModel:  # offers the effects its condition columns allow
        return cls(dataset.model_config, tuple(c.name for c in dataset.conditions))
    return cls(dataset.model_config)
