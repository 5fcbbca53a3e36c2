"""The models the loop knows, by the name a dataset's ``[model]`` table gives.

Models are entry points of the group :data:`GROUP`, so the loop never imports the package a
model lives in until a dataset names it, and ``dragline_sim`` never imports
``dragline_perception``. ``setup.py`` registers the built-in ones:

- ``stereo_ranging`` (``dragline_perception.loop_models``): the thesis's two-camera range
  (eq. 4.18) from box columns and tilt readings, with the stereo rig's errors as effects.
- ``newlands_payload``: the bucket-fill model's payload against bulk density, from the runs
  of a validation report, with effects the residuals of the Newlands field payloads could
  call for.
- ``triaxial_friction``: the DEM triaxial cell's friction angle against micro-parameters.

A package of one's own adds a model with an entry point, e.g.
``"dragline.loop_models": ["my_model = my_package.loop:MyModel"]``. How :func:`model_for`
builds it: a classmethod ``from_dataset(dataset)`` when the class has one; else
``cls(config, <second argument>)`` where a second parameter named ``columns`` receives the
dataset's condition column names and one named ``source_dir`` the dataset file's folder;
else ``cls(config)``.
"""

from __future__ import annotations

import inspect
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Any

from dragline_sim.errors import ConfigError
from dragline_sim.loop.dataset import MeasuredDataset
from dragline_sim.loop.model import LoopModel
from dragline_sim.loop.newlands_model import NewlandsPayloadModel
from dragline_sim.loop.triaxial_model import TriaxialFrictionModel, triaxial_grid_point

__all__ = [
    "GROUP",
    "NewlandsPayloadModel",
    "TriaxialFrictionModel",
    "model_class",
    "model_classes",
    "model_for",
    "model_names",
    "registered",
    "triaxial_grid_point",
]

GROUP = "dragline.loop_models"


def registered() -> dict[str, EntryPoint]:
    """The registered models by name (nothing is imported)."""
    return {ep.name: ep for ep in entry_points(group=GROUP)}


def model_names() -> list[str]:
    return sorted(registered())


def model_class(name: str) -> type[LoopModel]:
    """The class registered as ``name``; ConfigError when there is none or it cannot load."""
    entry = registered().get(name)
    if entry is None:
        raise ConfigError(f"unknown model {name!r}; known: {model_names()}")
    try:
        cls = entry.load()
    except (ImportError, AttributeError) as err:
        raise ConfigError(f"model {name!r} ({entry.value}) cannot be loaded: {err}") from err
    if not (isinstance(cls, type) and issubclass(cls, LoopModel)):
        raise ConfigError(f"model {name!r} ({entry.value}) is not a LoopModel class")
    return cls


def model_classes() -> dict[str, type[LoopModel]]:
    """Every registered model's class, by name (imports them all: ``dragline loop models``)."""
    return {name: model_class(name) for name in model_names()}


def _second_parameter(cls: type) -> str | None:
    parameters = list(inspect.signature(cls.__init__).parameters.values())[2:3]  # self, config
    return parameters[0].name if parameters else None


def model_for(dataset: MeasuredDataset) -> LoopModel:
    """The model a dataset names, built from its ``[model]`` settings (see the module doc)."""
    if dataset.model not in registered():
        raise ConfigError(
            f"dataset {dataset.name}: unknown model {dataset.model!r}; known: {model_names()}"
        )
    cls = model_class(dataset.model)
    from_dataset = getattr(cls, "from_dataset", None)
    if callable(from_dataset):
        return from_dataset(dataset)
    second = _second_parameter(cls)
    if second == "columns":  # offers the effects its condition columns allow
        return cls(dataset.model_config, tuple(c.name for c in dataset.conditions))
    if second == "source_dir":
        return cls(dataset.model_config, dataset.source.parent if dataset.source else Path("."))
    return cls(dataset.model_config)


def __getattr__(name: str) -> Any:
    """``MODELS`` (name -> class) and a registered model's class by its class name, e.g.
    ``from dragline_sim.loop.models import StereoRangingModel``, loaded through the registry."""
    if name == "MODELS":
        return model_classes()
    for entry in registered().values():
        if entry.attr == name:
            return model_class(entry.name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
