"""Stereo bags: sample bags with ground truth, replay through the pipeline, ranging accuracy.

Layers, one way: :mod:`.errors` <- :mod:`.convert` (messages <-> arrays and records) and
:mod:`.reading` (a bag's messages, up to the damage) <- :mod:`.frames` (messages -> stereo
frames) <- :mod:`.replay` (frames -> pipeline -> results bag) and :mod:`.accuracy` (frames ->
pipeline -> scores against :mod:`.ground_truth`); :mod:`.sample` writes bags and their ground
truth from :mod:`dragline_perception.data.stereo_scenes`. Stamps are integer nanoseconds.
"""

from dragline_perception.bags.errors import BagError, FrameError

__all__ = ["BagError", "FrameError"]
