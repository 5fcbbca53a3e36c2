"""The ground truth of a generated stereo bag: ``ground_truth.json`` inside the bag folder.

One JSON document (format ``dragline_perception/stereo_ground_truth``, version 1; field list in
``docs/sample_bag.md``): the rig (baseline, camera height, field of view, tilt-sensor noise,
both cameras' intrinsics), the cycle's sampling, the bag's topics, and per frame its phase,
stamps, true and measured tilts and every object's class, true position, true range and pixel
boxes in each view. Lengths in metres, angles in radians, stamps in integer nanoseconds, pixel
boxes ``[xmin, ymin, xmax, ymax]`` in annotation pixels (``data/annotations.py``), centres in
``K`` pixels (``ranging/camera.py``).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dragline_perception.bags.errors import BagError
from dragline_perception.data.stereo_scenes import (
    CycleConfig,
    RigConfig,
    StereoSceneFrame,
    TrueObject,
    ViewTruth,
)
from dragline_perception.detection.classes import CLASS_NAMES
from dragline_perception.ranging.camera import PinholeIntrinsics
from dragline_sim.files import write_text

__all__ = [
    "FORMAT",
    "GROUND_TRUTH_FILE",
    "FrameTruth",
    "GroundTruth",
    "frame_truth",
    "ground_truth_document",
    "read_ground_truth",
    "write_ground_truth",
]

GROUND_TRUTH_FILE = "ground_truth.json"
FORMAT = "dragline_perception/stereo_ground_truth"
VERSION = 1


@dataclass(frozen=True)
class FrameTruth:
    """A :class:`StereoSceneFrame` without its images."""

    index: int
    phase: str
    time_s: float
    left_stamp_ns: int
    right_stamp_ns: int
    left_tilt_stamp_ns: int
    right_tilt_stamp_ns: int
    left_tilt_rad: float
    right_tilt_rad: float
    left_tilt_measured_rad: float
    right_tilt_measured_rad: float
    objects: tuple[TrueObject, ...]


@dataclass(frozen=True)
class GroundTruth:
    """A read ``ground_truth.json``: the rig, both intrinsics and the frames in order."""

    rig: RigConfig
    left_intrinsics: PinholeIntrinsics
    right_intrinsics: PinholeIntrinsics
    seed: int
    frames: tuple[FrameTruth, ...]
    document: dict[str, Any]

    def by_left_stamp(self) -> dict[int, FrameTruth]:
        """Frames keyed by their left image stamp (nanoseconds), the pipeline frame's stamp."""
        return {frame.left_stamp_ns: frame for frame in self.frames}


def frame_truth(frame: StereoSceneFrame) -> FrameTruth:
    """The ground truth part of a generated frame."""
    fields = {f.name for f in dataclasses.fields(FrameTruth)}
    return FrameTruth(**{name: getattr(frame, name) for name in fields})


def _view(view: ViewTruth | None) -> dict[str, Any] | None:
    if view is None:
        return None
    return {
        "centre_px": list(view.centre_px),
        "depth_m": view.depth_m,
        "height_px": view.height_px,
        "projected_box": list(view.projected_box),
        "visible_box": None if view.visible_box is None else list(view.visible_box),
        "visible_fraction": view.visible_fraction,
        "difficult": view.difficult,
    }


def _object(obj: TrueObject) -> dict[str, Any]:
    return {
        "object_id": obj.object_id,
        "class_id": obj.class_id,
        "label": obj.label,
        "position_m": list(obj.position_m),
        "range_m": obj.range_m,
        "visible_in_both": obj.visible_in_both,
        "left": _view(obj.left),
        "right": _view(obj.right),
    }


def _frame(frame: FrameTruth) -> dict[str, Any]:
    record = {f.name: getattr(frame, f.name) for f in dataclasses.fields(FrameTruth)}
    record["objects"] = [_object(obj) for obj in frame.objects]
    return record


def ground_truth_document(
    rig: RigConfig,
    cycle: CycleConfig,
    seed: int,
    frames: Iterable[FrameTruth],
    bag: dict[str, Any],
) -> dict[str, Any]:
    """The JSON document of a generated sequence; ``bag`` describes its storage and topics."""
    intrinsics = dataclasses.asdict(rig.intrinsics())
    return {
        "format": FORMAT,
        "version": VERSION,
        "units": "metres, radians, nanosecond stamps, pixels",
        "seed": seed,
        "rig": {**dataclasses.asdict(rig), "left": intrinsics, "right": intrinsics},
        "cycle": {
            **{k: v for k, v in dataclasses.asdict(cycle).items() if k != "site"},
            "phase_durations_s": list(cycle.phase_durations_s),
            "site": [
                {"class_id": s.class_id, "ground_xy_m": list(s.ground_xy_m), "mirror": s.mirror}
                for s in cycle.site
            ],
        },
        "bag": bag,
        "class_names": list(CLASS_NAMES),
        "frames": [_frame(frame) for frame in frames],
    }


def write_ground_truth(path: str | Path, document: dict[str, Any]) -> None:
    """Write the document as indented JSON (UTF-8)."""
    write_text(Path(path), json.dumps(document, indent=1) + "\n", encoding="utf-8")


def _read_view(data: dict[str, Any] | None) -> ViewTruth | None:
    if data is None:
        return None
    box = data["visible_box"]
    return ViewTruth(
        tuple(data["centre_px"]),
        float(data["depth_m"]),
        float(data["height_px"]),
        tuple(data["projected_box"]),
        None if box is None else tuple(box),
        float(data["visible_fraction"]),
        bool(data["difficult"]),
    )


def _read_frame(data: dict[str, Any]) -> FrameTruth:
    objects = tuple(
        TrueObject(
            int(o["object_id"]),
            int(o["class_id"]),
            tuple(o["position_m"]),
            float(o["range_m"]),
            _read_view(o["left"]),
            _read_view(o["right"]),
        )
        for o in data["objects"]
    )
    names = [f.name for f in dataclasses.fields(FrameTruth) if f.name != "objects"]
    return FrameTruth(**{name: data[name] for name in names}, objects=objects)


def read_ground_truth(path: str | Path) -> GroundTruth:
    """Read ``ground_truth.json`` (or the one inside a bag folder); raises :class:`BagError`."""
    path = Path(path)
    if path.is_dir():
        path = path / GROUND_TRUTH_FILE
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise BagError(f"cannot read ground truth {path}: {err}") from err
    if document.get("format") != FORMAT or document.get("version") != VERSION:
        raise BagError(
            f"{path} is not {FORMAT} version {VERSION} (format {document.get('format')!r}, "
            f"version {document.get('version')!r}); regenerate it with 'dragline sample-bag'"
        )
    try:
        rig_fields = {f.name for f in dataclasses.fields(RigConfig)}
        rig = RigConfig(**{k: v for k, v in document["rig"].items() if k in rig_fields})
        left = PinholeIntrinsics(**document["rig"]["left"])
        right = PinholeIntrinsics(**document["rig"]["right"])
        frames = tuple(_read_frame(frame) for frame in document["frames"])
    except (KeyError, TypeError, ValueError) as err:
        raise BagError(f"{path} is missing or has a bad field: {err!r}") from err
    return GroundTruth(rig, left, right, int(document["seed"]), frames, document)
