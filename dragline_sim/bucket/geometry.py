"""Dragline bucket geometry: a parametric bucket, its capacity, measuring region and zones.

Bucket frame (thesis 3.3.3, Figure 3.23): x forward (the drag direction, lip leading), y across
the width (centred), z up. The origin lies on the centre line of the lip's cutting edge (x, y)
at floor level (z): the floor is at z = 0, the body at x <= 0, and the cutting edge at x = 0,
z = -lip drop, because the lip plate slopes down from the floor towards it. The bucket mesh is
built for ``RigidMotion.center = 0``, so x_world = R x_bucket + translation
(:func:`to_bucket_frame`). Lengths m, volumes m^3, angles degrees. Rigging is omitted and the
arch is optional (the thesis omits both).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq
from scipy.spatial import ConvexHull

from dragline_sim.dem.analysis import sphere_box_volume
from dragline_sim.dem.boundaries import RigidMotion, TriangleMesh
from dragline_sim.dem.contact import LinearContactModel
from dragline_sim.errors import ConfigError, MeshError

__all__ = [
    "BucketDesign", "MeasuringRegion", "Zone", "bucket_surface", "bucket_triangle_mesh",
    "density_zones", "esco_mark_iv", "from_bucket_frame", "load_bucket_mesh", "measuring_region",
    "measuring_region_from_mesh", "struck_capacity_m3", "to_bucket_frame", "write_bucket_stl",
    "zone_densities",
]  # fmt: skip

MAX_DIMENSION_M = 30.0  # a larger bucket dimension is taken as a unit error
BUCKET_EXTENT_RANGE_M = (0.3, 30.0)  # largest extent of a loaded bucket mesh, m
ZONE_AHEAD_M = (5.0, 3.0, 1.0)  # centres of density Regions I, II, III ahead of the lip, m
ZONE_DEPTH_M = (-0.5, 0.5)  # z span of Regions I-III: 1 m from 0.5 m below floor level, m


def _check(name: str, value, lo: float, hi: float, lo_open=False, hi_open=False) -> None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not ((v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)):
        ops = ("<" if lo_open else "<=", "<" if hi_open else "<=")
        raise ConfigError(
            f"BucketDesign.{name} = {value!r} is out of range; use {lo:g} {ops[0]} {name} "
            f"{ops[1]} {hi:g}"
        )


_RANGES = {  # field: (lo, hi, lo excluded, hi excluded)
    "width_m": (0, MAX_DIMENSION_M, True, False), "height_m": (0, MAX_DIMENSION_M, True, False),
    "length_m": (0, MAX_DIMENSION_M, True, False), "side_inclination_deg": (0, 45, False, True),
    "rear_inclination_deg": (0, 60, False, True), "lip_angle_deg": (0, 60, False, False),
    "teeth": (0, 20, False, False), "tooth_length_m": (0, 2, False, False),
    "arch_section_m": (0, 2, True, False),
}  # fmt: skip


def _tan(degrees: float) -> float:
    return math.tan(math.radians(degrees))


@dataclass(frozen=True)
class BucketDesign:
    """A dragline bucket made of flat plates (SI units, angles in degrees).

    width_m: inner width at the top of the side walls; height_m: floor to top of side walls;
    length_m: horizontal distance from the cutting edge to the top of the rear wall (overall
    length, teeth excluded). side_inclination_deg: each side wall leans outwards from floor to
    top (0 = vertical; the floor is narrower than the top). rear_inclination_deg: the rear wall
    leans back. lip_angle_deg, lip_length_m: a front plate sloping down from the floor to the
    cutting edge. teeth, tooth_length_m: wedges protruding from the cutting edge along the lip
    slope. arch, arch_section_m: a square bar across the front on top of the side walls.
    plate_thickness_m: 0 gives a single-surface mesh (enough for DEM, whose triangle contacts are
    two-sided); > 0 a closed shell grown outwards. rated_capacity_m3: the manufacturer's figure
    for fill factors (None: use the struck capacity).
    Derived (m): lip_drop_m (floor above cutting edge), lip_root_x_m (x of the floor-lip crease),
    floor_width_m, lip_edge_width_m, rear_floor_x_m (x of the rear wall's foot), floor_length_m.
    """

    width_m: float
    height_m: float
    length_m: float
    side_inclination_deg: float = 0.0
    rear_inclination_deg: float = 0.0
    lip_angle_deg: float = 0.0
    lip_length_m: float = 0.5
    teeth: int = 0
    tooth_length_m: float = 0.0
    arch: bool = False
    arch_section_m: float = 0.3
    plate_thickness_m: float = 0.0
    rated_capacity_m3: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.teeth, bool) or not isinstance(self.teeth, int | np.integer):
            raise ConfigError(f"BucketDesign.teeth = {self.teeth!r} must be an integer 0..20")
        if not isinstance(self.arch, bool):
            raise ConfigError(f"BucketDesign.arch = {self.arch!r} must be True or False")
        for name, (lo, hi, lo_open, hi_open) in _RANGES.items():
            _check(name, getattr(self, name), lo, hi, lo_open, hi_open)
        _check("lip_length_m", self.lip_length_m, 0.0, self.length_m, lo_open=True, hi_open=True)
        if self.lip_edge_width_m <= 0.0:
            limit = math.degrees(math.atan(self.width_m / (2 * (self.height_m + self.lip_drop_m))))
            raise ConfigError(
                f"BucketDesign.side_inclination_deg = {self.side_inclination_deg!r} leaves no "
                f"floor or lip edge; use side_inclination_deg < {limit:.4g} for this width, "
                "height and lip"
            )
        if self.floor_length_m <= 0.0:
            raise ConfigError(
                f"BucketDesign.rear_inclination_deg = {self.rear_inclination_deg!r} and "
                f"lip_length_m = {self.lip_length_m!r} leave no floor; reduce them so that "
                "height_m tan(rear_inclination) + lip_length_m cos(lip_angle) < length_m"
            )
        if self.teeth > 0 and self.tooth_length_m == 0.0:
            raise ConfigError(f"BucketDesign.teeth = {self.teeth} needs tooth_length_m > 0")
        sizes = (self.height_m, self.lip_length_m, self.floor_width_m, self.floor_length_m)
        _check("plate_thickness_m", self.plate_thickness_m, 0.0, 0.25 * min(sizes))
        if self.rated_capacity_m3 is not None:
            _check("rated_capacity_m3", self.rated_capacity_m3, 0.0, 1000.0, lo_open=True)

    @property
    def lip_drop_m(self) -> float:
        return self.lip_length_m * math.sin(math.radians(self.lip_angle_deg))

    @property
    def lip_root_x_m(self) -> float:
        return -self.lip_length_m * math.cos(math.radians(self.lip_angle_deg))

    @property
    def floor_width_m(self) -> float:
        return self.width_m - 2 * self.height_m * _tan(self.side_inclination_deg)

    @property
    def lip_edge_width_m(self) -> float:  # the side-wall planes continue down to the edge
        return self.floor_width_m - 2 * self.lip_drop_m * _tan(self.side_inclination_deg)

    @property
    def rear_floor_x_m(self) -> float:
        return -self.length_m + self.height_m * _tan(self.rear_inclination_deg)

    @property
    def floor_length_m(self) -> float:
        return self.lip_root_x_m - self.rear_floor_x_m


# The ten corners of the plate body; each is where three planes meet (plates or the open
# boundary planes "top", z = height, and "front", x = 0).
_CORNER_PLANES = (
    ("floor", "rear", "left"), ("floor", "rear", "right"), ("floor", "lip", "left"),
    ("floor", "lip", "right"), ("lip", "left", "front"), ("lip", "right", "front"),
    ("rear", "left", "top"), ("rear", "right", "top"), ("left", "top", "front"),
    ("right", "top", "front"),
)  # fmt: skip
# Corner loops of the plates; each is triangulated as a fan from its first corner.
_PLATES = {
    "floor": (0, 2, 3, 1), "lip": (2, 4, 5, 3), "rear": (0, 1, 7, 6),
    "left": (8, 6, 0, 2, 4), "right": (9, 7, 1, 3, 5),
}  # fmt: skip


def _corners(d: BucketDesign) -> NDArray:
    """(10, 3) corners of the plate body in the bucket frame, m, in _CORNER_PLANES order."""
    xr, xf, h, top = d.rear_floor_x_m, d.lip_root_x_m, d.height_m, -d.length_m
    f, e, w = d.floor_width_m / 2, d.lip_edge_width_m / 2, d.width_m / 2
    rows = [(xr, -f, 0), (xr, f, 0), (xf, -f, 0), (xf, f, 0), (0, -e, -d.lip_drop_m)]
    rows += [(0, e, -d.lip_drop_m), (top, -w, h), (top, w, h), (0, -w, h), (0, w, h)]
    return np.array(rows, dtype=float)


def _inward_normals(d: BucketDesign) -> dict[str, NDArray]:
    """Unit normals of the plate planes, pointing into the bucket (boundary planes outwards)."""
    ts, tr = _tan(d.side_inclination_deg), _tan(d.rear_inclination_deg)
    a = math.radians(d.lip_angle_deg)
    raw = {"floor": (0, 0, 1), "lip": (math.sin(a), 0, math.cos(a)), "rear": (1, 0, tr)}
    raw |= {"left": (0, 1, ts), "right": (0, -1, ts), "top": (0, 0, 1), "front": (1, 0, 0)}
    return {k: np.array(v, dtype=float) / np.linalg.norm(v) for k, v in raw.items()}


def _plate_faces(corners: NDArray, normals: dict[str, NDArray]) -> NDArray:
    """(12, 3) triangles of the plates, wound so their normals point into the bucket."""
    faces = []
    for name, loop in _PLATES.items():
        fan = [(loop[0], loop[i], loop[i + 1]) for i in range(1, len(loop) - 1)]
        t = corners[np.array(fan)]
        area_vector = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]).sum(axis=0)
        faces += fan if area_vector @ normals[name] > 0 else [f[::-1] for f in fan]
    return np.array(faces, dtype=np.int64)


def _thick_shell(corners: NDArray, faces: NDArray, d: BucketDesign) -> tuple[NDArray, NDArray]:
    """A closed shell: the inner surface, its outward offset by the plate thickness, and a rim.

    Each outer corner is where the offset plates (and the unmoved boundary planes) meet; where
    two of them coincide (a flat lip), least squares picks the offset perpendicular to both.
    """
    normals = _inward_normals(d)
    offsets = []
    for planes in _CORNER_PLANES:
        matrix = np.array([normals[p] for p in planes])
        shift = np.array([0.0 if p in ("top", "front") else -1.0 for p in planes])
        offsets.append(np.linalg.lstsq(matrix, shift, rcond=None)[0])
    outer = corners + d.plate_thickness_m * np.array(offsets)
    n = len(corners)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    keys, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    boundary = {tuple(k) for k in keys[counts == 1]}
    rim = [(b, a, a + n, b, a + n, b + n) for a, b in directed if tuple(sorted((a, b))) in boundary]
    all_faces = np.vstack([faces, faces[:, ::-1] + n, np.array(rim).reshape(-1, 3)])
    return np.vstack([corners, outer]), all_faces


def _teeth(d: BucketDesign) -> list[trimesh.Trimesh]:
    """Closed wedges on the cutting edge: a base w x t, a chisel tip half as wide."""
    a = math.radians(d.lip_angle_deg)
    along = np.array([math.cos(a), 0.0, -math.sin(a)])
    normal = np.array([math.sin(a), 0.0, math.cos(a)])
    spacing = d.lip_edge_width_m / max(d.teeth, 1)
    width, length = 0.5 * spacing, d.tooth_length_m
    thick = min(0.3 * length, width)
    teeth = []
    for k in range(d.teeth):
        base = np.array([0.0, -d.lip_edge_width_m / 2 + (k + 0.5) * spacing, -d.lip_drop_m])
        pts = [base + sy * width / 2 * np.eye(3)[1] + sn * thick / 2 * normal
               for sy in (-1, 1) for sn in (-1, 1)]  # fmt: skip
        pts += [base + length * along + sy * width / 4 * np.eye(3)[1] for sy in (-1, 1)]
        teeth.append(trimesh.convex.convex_hull(np.array(pts)))
    return teeth


def bucket_surface(design: BucketDesign) -> trimesh.Trimesh:
    """The bucket's surface mesh in the bucket frame, m.

    With plate_thickness_m = 0: an open surface (floor, lip, two side walls, rear wall) with
    shared edges, consistent winding and normals pointing into the bucket. With thickness: a
    closed shell, normals out of the steel. Teeth and the arch are separate closed solids.
    """
    corners = _corners(design)
    faces = _plate_faces(corners, _inward_normals(design))
    if design.plate_thickness_m > 0:
        corners, faces = _thick_shell(corners, faces, design)
    parts = [trimesh.Trimesh(corners, faces, process=False)] + _teeth(design)
    if design.arch:
        s, w, h = design.arch_section_m, design.width_m / 2, design.height_m
        parts.append(trimesh.creation.box(bounds=[(-s, -w, h), (0.0, w, h + s)]))
    vertices, faces, count = [], [], 0
    for part in parts:
        vertices.append(np.asarray(part.vertices, dtype=float))
        faces.append(np.asarray(part.faces, dtype=np.int64) + count)
        count += len(part.vertices)
    return trimesh.Trimesh(np.vstack(vertices), np.vstack(faces), process=False)


def bucket_triangle_mesh(
    design: BucketDesign,
    motion: RigidMotion | None = None,
    model: LinearContactModel | None = None,
    name: str = "bucket",
) -> TriangleMesh:
    """The bucket as a DEM wall; ``motion`` must have center = 0 (the bucket-frame origin)."""
    motion = RigidMotion() if motion is None else motion
    if np.any(motion.center != 0.0):
        raise ConfigError(
            f"bucket motion.center is {motion.center}; the bucket mesh and to_bucket_frame use "
            "center = 0 (the lip edge): put the pivot offset into the translation instead"
        )
    surface = bucket_surface(design)
    return TriangleMesh(surface.vertices, surface.faces, name=name, motion=motion, model=model)


def write_bucket_stl(design: BucketDesign, path: str | Path) -> Path:
    """Write the bucket surface as a binary STL in metres; returns the path."""
    path = Path(path)
    bucket_surface(design).export(path, file_type="stl")
    return path


def load_bucket_mesh(path: str | Path, scale: float = 1.0, name: str | None = None) -> TriangleMesh:
    """Load a user's bucket (STL/OBJ, ``scale`` converts file units to m) as a DEM wall.

    Raises MeshError for a largest extent outside BUCKET_EXTENT_RANGE_M (a unit error), and, from
    TriangleMesh.load, for missing files, degenerate or duplicated faces, inconsistent winding.
    """
    path = Path(path)
    if not (math.isfinite(scale) and scale > 0):
        raise ConfigError(f"scale = {scale!r} must be a positive number (file units to metres)")
    try:  # units first: the engine's own extent check is wider and less specific
        extent = scale * np.ptp(trimesh.load(path, force="mesh", process=False).vertices, 0).max()
    except Exception:  # missing or unreadable: TriangleMesh.load below says why
        extent = None
    lo, hi = BUCKET_EXTENT_RANGE_M
    if extent is not None and not lo <= extent <= hi:
        raise MeshError(
            f"bucket mesh {path} spans {extent:g} m with scale={scale:g}, outside {lo:g}..{hi:g} "
            "m: it looks like the wrong unit; pass scale=0.001 for millimetres, 0.0254 for "
            "inches (or 1000 for kilometres)"
        )
    return TriangleMesh.load(path, scale=scale, **({} if name is None else {"name": name}))


def _interior_pieces(d: BucketDesign, extension: float = 0.0) -> list[NDArray]:
    """Corner points of the convex pieces of the interior below z = height (1 + extension).

    The interior is not convex where the lip bends down from the floor, so it is split there:
    the body above the floor plane and, for a sloping lip, the wedge above the lip plate.
    """
    c = _corners(d)
    f, h = d.floor_width_m / 2, d.height_m
    front_floor = np.array([(0.0, -f, 0.0), (0.0, f, 0.0)])
    rim = c[6:10]
    body = [c[:2], front_floor, rim]
    if extension > 0:
        body.append(rim + (0.0, 0.0, extension * h))
    pieces = [np.vstack(body)]
    if d.lip_drop_m > 1e-9 * h:
        pieces.append(np.vstack([c[2:4], front_floor, c[4:6]]))
    return pieces


def struck_capacity_m3(design: BucketDesign) -> float:
    """Struck capacity, m^3: the interior below the plane of the side-wall tops.

    Bounded by the floor, the lip plate, the side walls, the rear wall and the vertical plane
    through the cutting edge (x = 0); teeth, arch and plate thickness do not count. Exact: the
    sum of the volumes of the interior's convex pieces.
    """
    return float(sum(ConvexHull(p).volume for p in _interior_pieces(design)))


@dataclass(frozen=True, eq=False)
class MeasuringRegion:
    """A payload-measuring region (thesis 3.3.6): a union of disjoint convex polytopes.

    halfspaces: one (K, 4) array per piece; a point x (m, bucket frame) is in the piece where
    every row gives n . x + c <= 0 (n the outward unit normal). volume_m3: total volume, m^3.
    """

    halfspaces: tuple[NDArray, ...]
    volume_m3: float

    def contains(self, points: ArrayLike, tol: float = 1e-9) -> NDArray:
        """(N,) bool: which of ``points`` (N, 3) m, bucket frame, lie in the region."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ConfigError(f"points must have shape (N, 3) in the bucket frame, got {pts.shape}")
        inside = np.zeros(len(pts), dtype=bool)
        for eq in self.halfspaces:
            inside |= np.all(pts @ eq[:, :3].T + eq[:, 3] <= tol, axis=1)
        return inside


def _region(pieces: list[NDArray]) -> MeasuringRegion:
    hulls = [ConvexHull(p) for p in pieces]
    planes = tuple(np.unique(h.equations.round(12), axis=0) for h in hulls)
    return MeasuringRegion(planes, float(sum(h.volume for h in hulls)))


def _check_extension(extension: float) -> None:
    if not (math.isfinite(extension) and 0 <= extension <= 5):
        raise ConfigError(f"extension = {extension!r} must be in 0..5 (fraction of the height)")


def measuring_region(design: BucketDesign, extension: float = 0.5) -> MeasuringRegion:
    """The interior (as in struck_capacity_m3) extended vertically by extension * height_m.

    The thesis extends it by 50 % of the bucket height to catch heaped material. Two pieces
    when the lip slopes (the interior bends down there), so nothing under the floor counts.
    """
    _check_extension(extension)
    return _region(_interior_pieces(design, extension))


def measuring_region_from_mesh(
    vertices: ArrayLike, extension: float = 0.5, height_m: float | None = None
) -> MeasuringRegion:
    """A measuring region for any bucket mesh: the convex hull of its vertices (V, 3), m, bucket
    frame, plus its top vertices (z >= max z - 1e-9) raised by extension * height_m (default:
    the vertices' z extent). A convex hull over-covers a non-convex bucket (a lip sloping down
    from the floor, teeth): pass the body without teeth, or use measuring_region for designs.
    """
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4 or not np.all(np.isfinite(v)):
        raise ConfigError(f"vertices must be finite with shape (V >= 4, 3), got {v.shape}")
    _check_extension(extension)
    height = float(np.ptp(v[:, 2])) if height_m is None else float(height_m)
    if not (math.isfinite(height) and height > 0):
        raise ConfigError(f"height_m = {height_m!r} must be positive, m")
    top = v[v[:, 2] >= v[:, 2].max() - 1e-9] + (0.0, 0.0, extension * height)
    return _region([np.vstack([v, top])])


@dataclass(frozen=True, eq=False)
class Zone:
    """An axis-aligned box in the bucket frame: lo, hi (3,) m."""

    name: str
    lo: NDArray
    hi: NDArray

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lo, dtype=float), np.asarray(self.hi, dtype=float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
            raise ConfigError(f"zone {self.name!r}: need lo < hi, shape (3,), got {lo}, {hi}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def volume_m3(self) -> float:
        return float(np.prod(self.hi - self.lo))


def density_zones(design: BucketDesign) -> list[Zone]:
    """The nine density zones of thesis Figure 5.17 (section 5.4), I..IX, bucket frame.

    I, II, III: 1 m long boxes centred ZONE_AHEAD_M (5, 3, 1 m) ahead of the cutting edge, over
    z in ZONE_DEPTH_M (from 0.5 m below to 0.5 m above floor level: the formation the lip cuts;
    the thesis does not give the depth). IV, V, VI: the lower half (0..h/2) of the interior's
    front, middle and rear thirds between the rear wall's foot and x = 0; VII, VIII, IX: the
    upper half. All span the floor width in y, so the inside boxes stay inside the bucket.
    """
    half, h = design.floor_width_m / 2, design.height_m
    z0, z1 = ZONE_DEPTH_M
    zones = [
        Zone(name, (c - 0.5, -half, z0), (c + 0.5, half, z1))
        for name, c in zip(("I", "II", "III"), ZONE_AHEAD_M, strict=True)
    ]
    x = np.linspace(design.rear_floor_x_m, 0.0, 4)
    thirds = ((x[2], x[3]), (x[1], x[2]), (x[0], x[1]))  # front, middle, rear
    for names, (za, zb) in ((("IV", "V", "VI"), (0.0, h / 2)), (("VII", "VIII", "IX"), (h / 2, h))):
        for name, (xa, xb) in zip(names, thirds, strict=True):
            zones.append(Zone(name, (xa, -half, za), (xb, half, zb)))
    return zones


def zone_densities(
    zones: list[Zone], position_bucket_frame: ArrayLike, radius: ArrayLike, mass: ArrayLike
) -> NDArray:
    """(Z,) bulk density of each zone, kg/m^3, from spheres: centres (N, 3) m in the bucket
    frame, radii (N,) m, masses (N,) kg. A sphere adds mass * (its volume inside the box,
    exact) / (its volume) to a zone."""
    x = np.asarray(position_bucket_frame, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ConfigError(f"positions must have shape (N, 3), got {x.shape}")
    r = np.broadcast_to(np.asarray(radius, dtype=float), (len(x),))
    m = np.asarray(mass, dtype=float)
    if m.shape != (len(x),):
        raise ConfigError(f"mass must have shape ({len(x)},), got {m.shape}")
    per_volume = m / (4.0 / 3.0 * np.pi * r**3)
    return np.array(
        [np.sum(per_volume * sphere_box_volume(x, r, z.lo, z.hi)) / z.volume_m3 for z in zones]
    )


def _frame(rotation: ArrayLike, translation: ArrayLike) -> tuple[NDArray, NDArray]:
    rot = np.asarray(rotation, dtype=float)
    t = np.asarray(translation, dtype=float)
    if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6):
        raise ConfigError(f"rotation must be a (3, 3) rotation matrix, got {rot!r}")
    if t.shape != (3,):
        raise ConfigError(f"translation must have shape (3,), got {t.shape}")
    return rot, t


def to_bucket_frame(points_world: ArrayLike, rotation: ArrayLike, translation: ArrayLike):
    """(N, 3) bucket-frame points of world points (N, 3), m: x_b = R^T (x_w - translation).

    The inverse of RigidMotion's x_w = R (x_b - c) + c + translation with center c = 0; take
    R and translation from ``mesh.motion.state(t)``."""
    rot, t = _frame(rotation, translation)
    return (np.asarray(points_world, dtype=float) - t) @ rot


def from_bucket_frame(points_bucket: ArrayLike, rotation: ArrayLike, translation: ArrayLike):
    """(N, 3) world points of bucket-frame points (N, 3), m: x_w = R x_b + translation."""
    rot, t = _frame(rotation, translation)
    return np.asarray(points_bucket, dtype=float) @ rot.T + t


SIDE_INCLINATION_RANGE_DEG = (0.0, 30.0)  # where the preset's capacity solve looks

# Esco Mark IV (thesis Table 3.5): width, height, length and rated capacity are the table's;
# the rear and lip shape and the teeth are assumptions; the side inclination is solved for.
_ESCO_MARK_IV = BucketDesign(
    width_m=4.0, height_m=2.7, length_m=5.2, rear_inclination_deg=15.0, lip_angle_deg=20.0,
    lip_length_m=0.6, teeth=5, tooth_length_m=0.45, rated_capacity_m3=42.8,
)  # fmt: skip


ESCO_MARK_IV_RATED_M3 = 42.8  # Table 3.5's rated capacity
# the capacity the thesis's text gives the same bucket in the Newlands field trial and in its
# PFC model (3.3.7: "the 47m^3 capacity Esco Mark IV"; Figure 3.30)
ESCO_MARK_IV_FIELD_TRIAL_M3 = 47.0


@functools.cache
def esco_mark_iv(capacity_m3: float = ESCO_MARK_IV_RATED_M3) -> BucketDesign:
    """The Esco Mark IV of Table 3.5 (4.0 x 2.7 x 5.2 m), with the side inclination (brentq)
    making the struck capacity equal ``capacity_m3`` (to 1e-9 relative; Table 3.5's rated
    42.8 m^3 by default), which is also its rated capacity for fill factors."""
    base = replace(_ESCO_MARK_IV, rated_capacity_m3=float(capacity_m3))

    def excess(angle: float) -> float:
        return struck_capacity_m3(replace(base, side_inclination_deg=angle)) - capacity_m3

    low, high = excess(SIDE_INCLINATION_RANGE_DEG[1]), excess(SIDE_INCLINATION_RANGE_DEG[0])
    if not low <= 0.0 <= high:
        raise ConfigError(
            f"an Esco Mark IV of 4.0 x 2.7 x 5.2 m holds {low + capacity_m3:.1f}-"
            f"{high + capacity_m3:.1f} m^3 (side walls at {SIDE_INCLINATION_RANGE_DEG[1]:g}-"
            f"{SIDE_INCLINATION_RANGE_DEG[0]:g} degrees); {capacity_m3} m^3 asked"
        )
    angle = brentq(excess, *SIDE_INCLINATION_RANGE_DEG, xtol=1e-12, rtol=1e-12)
    return replace(base, side_inclination_deg=float(angle))
