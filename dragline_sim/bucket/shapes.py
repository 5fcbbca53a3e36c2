"""A scenario's bucket as the run needs it: surface split into body and lip (so the cutting
force f4 of eq. 3.36 is the force on the lip and teeth), measuring region, density zones, rated
capacity and main dimensions, all in the bucket frame of :mod:`dragline_sim.bucket.geometry`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from dragline_sim.bucket import geometry
from dragline_sim.errors import MeshError

LIP_FRACTION_OF_FILE_BUCKET = 0.1  # a file bucket's lip: faces in the front 10 % of its length


@dataclass(frozen=True)
class Part:
    vertices: np.ndarray  # (V, 3) m, bucket frame
    faces: np.ndarray  # (F, 3)


@dataclass(frozen=True)
class BucketShape:
    name: str
    surface: object  # trimesh.Trimesh, bucket frame
    body: Part
    lip: Part
    region: geometry.MeasuringRegion
    zones: list
    rated_capacity_m3: float
    length_m: float
    width_m: float
    height_m: float

    def write_stl(self, path: str | Path) -> Path:
        path = Path(path)
        self.surface.export(path)
        return path


def _split(surface, lip_faces: np.ndarray) -> tuple[Part, Part]:
    """Two parts (body, lip) with their own compact vertex arrays."""
    parts = []
    for mask in (~lip_faces, lip_faces):
        faces = np.asarray(surface.faces)[mask]
        used, inverse = np.unique(faces, return_inverse=True)
        parts.append(Part(np.asarray(surface.vertices)[used], inverse.reshape(-1, 3)))
    if len(parts[1].faces) == 0 or len(parts[0].faces) == 0:
        raise MeshError(
            "the bucket has no lip faces at its front (or nothing else); check that "
            "its lip is at x = 0 and the body at x < 0 (bucket frame)"
        )
    return parts[0], parts[1]


def scaled(design: geometry.BucketDesign, factor: float) -> geometry.BucketDesign:
    """A geometrically similar design: every length times ``factor``, capacity times its cube."""
    values = {f.name: getattr(design, f.name) for f in fields(geometry.BucketDesign)}
    for name, value in values.items():
        if name.endswith("_m") and isinstance(value, float):
            values[name] = value * factor
    values["rated_capacity_m3"] = design.rated_capacity_m3 * factor**3
    return geometry.BucketDesign(**values)


def design_of(bucket: dict) -> geometry.BucketDesign:
    """The preset at the scenario's ``capacity_m3`` (default Table 3.5's 42.8 m^3), scaled by
    its ``scale`` (default 1), with its design overrides."""
    names = {f.name for f in fields(geometry.BucketDesign)}
    overrides = {k: v for k, v in bucket.items() if k in names}
    base = geometry.esco_mark_iv(float(bucket.get("capacity_m3", geometry.ESCO_MARK_IV_RATED_M3)))
    if float(bucket.get("scale", 1.0)) != 1.0:
        base = scaled(base, float(bucket["scale"]))
    if not overrides:
        return base
    values = {f.name: getattr(base, f.name) for f in fields(geometry.BucketDesign)}
    values.update(overrides)
    return geometry.BucketDesign(**values)


def bucket_shape(scenario) -> BucketShape:
    """The scenario's bucket (preset with overrides, or a user's STL/OBJ file)."""
    bucket = scenario.bucket
    if "file" in bucket:
        path = Path(bucket["file"])
        if not path.is_absolute():
            path = scenario.source_dir / path
        mesh = geometry.load_bucket_mesh(path, scale=float(bucket.get("scale", 1.0)))
        import trimesh

        surface = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        lo, hi = surface.bounds
        length, width, height = hi - lo
        tri_x = surface.vertices[surface.faces][:, :, 0]
        lip = np.all(tri_x >= hi[0] - LIP_FRACTION_OF_FILE_BUCKET * length, axis=1)
        body, lip_part = _split(surface, lip)
        region = geometry.measuring_region_from_mesh(surface.vertices, 0.5, float(height))
        box_design = geometry.BucketDesign(
            width_m=float(width), height_m=float(height), length_m=float(length)
        )
        return BucketShape(
            path.stem,
            surface,
            body,
            lip_part,
            region,
            geometry.density_zones(box_design),
            float(bucket["rated_capacity_m3"]),
            float(length),
            float(width),
            float(height),
        )
    design = design_of(bucket)
    surface = geometry.bucket_surface(design)
    tri = np.asarray(surface.vertices)[np.asarray(surface.faces)]
    # the lip plate and the teeth: at or below floor level, ahead of the lip's root
    lip = np.all((tri[:, :, 0] >= design.lip_root_x_m - 1e-6) & (tri[:, :, 2] <= 1e-6), axis=1)
    body, lip_part = _split(surface, lip)
    return BucketShape(
        bucket.get("preset", "bucket"),
        surface,
        body,
        lip_part,
        geometry.measuring_region(design, 0.5),
        geometry.density_zones(design),
        design.rated_capacity_m3,
        design.length_m,
        design.width_m,
        design.height_m,
    )
