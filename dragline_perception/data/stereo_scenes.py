"""Stereo sequences of a dragline cycle with known geometry: two drawn views and ground truth.

A test and calibration scene for the distance measurement of thesis 4.4.6. Two pinhole cameras
sit a baseline apart on the dragline and are turned toward the bucket; the scene is one loading
cycle (:data:`~dragline_perception.evaluation.video.PHASES`: pre-load swing, loading, hoisting,
post-load swing, dumping) with the bucket moving and equipment and a person standing still.

Geometry (metres, radians; the frame of :mod:`dragline_perception.ranging.camera`):

* World: origin on the ground below the baseline mid-point, X along the baseline toward the
  right camera, Y forward, Z up. Camera 1 (left) is at ``(-b/2, 0, camera_height)``, camera 2
  (right) at ``(+b/2, 0, camera_height)``. The cameras are upright and unpitched; each is turned
  about the vertical by its tilt, the interior angle between the baseline and its optical axis
  (``StereoGeometry``'s convention), here the angle that aims it at the bucket a moment ago
  (``aim_lag_s``), so the bucket is near, not at, the image centre.
* An object is a flat silhouette of real size (:data:`OBJECT_HEIGHT_M`; its width follows
  from the silhouette's aspect, :data:`~dragline_perception.data.synthetic_sprites.ASPECT`)
  centred at its true position; it is drawn with the scene renderer at its projected centre in
  each view, ``height_px = fy * height_m / depth`` (depth along that camera's optical axis).
* Its true range ``S`` is the distance from the baseline mid-point to the object's foot in the
  triangulation plane (the horizontal plane of the cameras): ``hypot(X, Y)``, as eq. 4.18 gives.
* The two views share one backdrop: a skyline 600 m away and a bench edge 130 m away, sampled
  as 3-D points and projected into each camera, so the horizon shifts between the views as a
  distant scene would. Terrain textures are anchored to each region's part of the image.
* Tilt sensors read the true tilt plus Gaussian noise (``tilt_noise_rad``), stamped a little
  before the image (``tilt_lead_ns``); the right camera's stamp lags the left's by
  ``right_skew_ns`` (the cameras are not hardware-triggered).

Everything, including sensor noise, is a function of the seed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from dragline_perception.data.synthetic import (
    Blur,
    Lighting,
    PlacedObject,
    SceneLayout,
    TerrainRegion,
    render_scene,
)
from dragline_perception.data.synthetic_layout import FORMATION_CLASS_IDS
from dragline_perception.data.synthetic_sprites import ASPECT
from dragline_perception.detection.classes import CLASS_NAMES, class_id
from dragline_perception.evaluation.video import PHASES
from dragline_perception.ranging.camera import (
    PIXEL_CENTRE_OFFSET,
    PinholeIntrinsics,
    StereoGeometry,
)

__all__ = [
    "OBJECT_HEIGHT_M",
    "BucketPath",
    "CycleConfig",
    "RigConfig",
    "StaticObject",
    "StereoSceneFrame",
    "TrueObject",
    "ViewTruth",
    "bucket_path",
    "bucket_pose",
    "cycle_frames",
    "default_site",
    "frame_times",
    "phase_at",
]

#: Real heights of the drawn classes, metres (widths follow from the silhouette aspect).
OBJECT_HEIGHT_M: dict[int, float] = {
    class_id("Blast Drill"): 15.0,
    class_id("Dozer"): 4.6,  # a D11-class dozer
    class_id("Dragline"): 60.0,
    class_id("Dragline Bucket"): 5.5,  # a 60-80 m3 bucket with its rigging
    class_id("Grader"): 4.0,
    class_id("Haul Truck"): 7.4,  # a 360 t truck
    class_id("Human"): 1.8,
    class_id("Loader"): 6.4,
    class_id("Shovel"): 18.0,
}
BUCKET = class_id("Dragline Bucket")
_NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class RigConfig:
    """The stereo rig. Lengths in metres, angles in radians, image sizes in pixels.

    Attributes:
        baseline_m: distance between the cameras (thesis x).
        camera_height_m: height of both optical centres above the ground.
        width, height: image size.
        hfov_rad: horizontal field of view; ``fx = fy = (width / 2) / tan(hfov / 2)``,
            principal point at the image centre (``cx = (width - 1) / 2``).
        tilt_noise_rad: standard deviation of each tilt sensor reading.
    """

    baseline_m: float = 30.0
    camera_height_m: float = 4.0
    width: int = 640
    height: int = 480
    hfov_rad: float = math.radians(32.0)
    tilt_noise_rad: float = math.radians(0.01)

    def __post_init__(self) -> None:
        if not (self.baseline_m > 0 and self.camera_height_m >= 0):
            raise ValueError("baseline_m must be > 0 and camera_height_m >= 0")
        if self.width < 16 or self.height < 16:
            raise ValueError(f"image size {self.width}x{self.height} is too small (>= 16 px)")
        if not 0 < self.hfov_rad < math.pi:
            raise ValueError(f"hfov_rad = {self.hfov_rad} must be in (0, pi)")
        if self.tilt_noise_rad < 0:
            raise ValueError("tilt_noise_rad must be >= 0")

    def intrinsics(self) -> PinholeIntrinsics:
        """Both cameras' intrinsics (the same lens on both)."""
        focal = 0.5 * self.width / math.tan(0.5 * self.hfov_rad)
        return PinholeIntrinsics(
            focal, focal, (self.width - 1) / 2, (self.height - 1) / 2, self.width, self.height
        )


@dataclass(frozen=True)
class StaticObject:
    """Equipment or a person standing still: class, ground position ``(X, Y)`` in metres."""

    class_id: int
    ground_xy_m: tuple[float, float]
    mirror: bool = False


def default_site() -> tuple[StaticObject, ...]:
    """The standing equipment and people of the default cycle (before per-seed jitter)."""
    return (
        StaticObject(class_id("Haul Truck"), (-30.0, 95.0), mirror=True),
        StaticObject(class_id("Loader"), (-24.0, 62.0)),
        StaticObject(class_id("Dozer"), (34.0, 54.0), mirror=True),
        StaticObject(class_id("Human"), (5.0, 30.0)),
    )


@dataclass(frozen=True)
class CycleConfig:
    """One dragline cycle and how it is sampled. Times in seconds, stamps in nanoseconds.

    Attributes:
        frames: number of stereo pairs, spread evenly over the cycle.
        phase_durations_s: duration of each of :data:`PHASES`, in order.
        frame_rate_hz: the cameras' frame rate; frame times fall on its clock, so a short
            sequence is the full-rate video decimated.
        start_ns: stamp of the cycle start.
        right_skew_ns: the right image's stamp minus the left's.
        tilt_lead_ns: how long before its image each tilt reading is stamped.
        aim_lag_s: the cameras aim at where the bucket was this long ago.
        site: standing objects; positions are jittered by ``site_jitter_m`` per seed.
        site_jitter_m: standard deviation of that jitter, and of the bucket path's key points.
        noise_sigma: image sensor noise, grey levels.
    """

    frames: int = 50
    phase_durations_s: tuple[float, float, float, float, float] = (12.0, 14.0, 6.0, 12.0, 6.0)
    frame_rate_hz: float = 15.0
    start_ns: int = 1_700_000_000 * _NS_PER_S
    right_skew_ns: int = 2_000_000
    tilt_lead_ns: int = 4_000_000
    aim_lag_s: float = 0.6
    site: tuple[StaticObject, ...] = field(default_factory=default_site)
    site_jitter_m: float = 1.5
    noise_sigma: float = 1.0

    def __post_init__(self) -> None:
        if self.frames < 1:
            raise ValueError(f"frames must be >= 1, got {self.frames}")
        if len(self.phase_durations_s) != len(PHASES) or min(self.phase_durations_s) <= 0:
            raise ValueError(f"need {len(PHASES)} positive phase durations")
        if self.frame_rate_hz <= 0:
            raise ValueError("frame_rate_hz must be > 0")

    @property
    def duration_s(self) -> float:
        """The cycle's duration, seconds."""
        return float(sum(self.phase_durations_s))


@dataclass(frozen=True)
class ViewTruth:
    """One object as one camera sees it. Pixel coordinates follow ``camera.py``.

    Attributes:
        centre_px: ``(u, v)`` projection of the object's centre (``K`` convention, pixel
            centres at integers).
        depth_m: the centre's depth along the optical axis, metres.
        height_px: drawn height, ``fy * height_m / depth_m``.
        projected_box: ``(xmin, ymin, xmax, ymax)`` of the full silhouette frame in annotation
            pixels (``[xmin, xmax)``, pixel ``j`` covering ``[j, j + 1)``), unclipped.
        visible_box: tight box of the object's visible pixels (annotation pixels), or None.
        visible_fraction: visible over drawn in-image pixels (occlusion lowers it).
        difficult: the renderer's flag (under 40 % visible), see ``synthetic.py``.
    """

    centre_px: tuple[float, float]
    depth_m: float
    height_px: float
    projected_box: tuple[float, float, float, float]
    visible_box: tuple[float, float, float, float] | None
    visible_fraction: float
    difficult: bool

    @property
    def visible(self) -> bool:
        """Visible and not marked difficult."""
        return self.visible_box is not None and not self.difficult


@dataclass(frozen=True)
class TrueObject:
    """One object in one frame: identity, true position and what each view shows.

    ``position_m`` is ``(X, Y, Z)`` in the world frame, ``Z`` the centre's height above the
    ground; ``range_m = hypot(X, Y)``; ``left``/``right`` are None when it is not in front of
    that camera or is off its image.
    """

    object_id: int
    class_id: int
    position_m: tuple[float, float, float]
    range_m: float
    left: ViewTruth | None
    right: ViewTruth | None

    @property
    def label(self) -> str:
        return CLASS_NAMES[self.class_id]

    @property
    def visible_in_both(self) -> bool:
        return bool(self.left and self.left.visible and self.right and self.right.visible)


@dataclass(frozen=True)
class StereoSceneFrame:
    """One stereo pair with its ground truth. Stamps in nanoseconds, angles in radians.

    ``left_tilt_rad``/``right_tilt_rad`` are the true tilts the views were drawn with;
    ``*_measured_rad`` are the tilt sensors' readings (what a bag carries).
    """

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
    left_image: np.ndarray
    right_image: np.ndarray


def frame_times(cycle: CycleConfig) -> np.ndarray:
    """``(frames,)`` frame times in seconds from the cycle start, on the camera clock."""
    period = cycle.duration_s / cycle.frames
    ticks = np.floor((np.arange(cycle.frames) + 0.5) * period * cycle.frame_rate_hz)
    return ticks / cycle.frame_rate_hz


def phase_at(cycle: CycleConfig, time_s: float) -> tuple[int, float]:
    """``(phase index, progress in [0, 1))`` at ``time_s`` (taken modulo the cycle)."""
    t = time_s % cycle.duration_s
    for index, duration in enumerate(cycle.phase_durations_s):
        if t < duration or index == len(PHASES) - 1:
            return index, min(t / duration, 1.0)
        t -= duration
    raise AssertionError("unreachable")


@dataclass(frozen=True)
class BucketPath:
    """Key points of the bucket's centre, metres: ``(X, Y, Z)``, and the swing pivot ``(X, Y)``."""

    dig_start: np.ndarray
    dig_end: np.ndarray
    hoisted: np.ndarray
    dump: np.ndarray
    dumped: np.ndarray
    pivot: np.ndarray


def bucket_path(rng: np.random.Generator, jitter_m: float) -> BucketPath:
    """The default cycle's bucket path, its key points jittered by ``jitter_m`` (metres)."""
    ground = OBJECT_HEIGHT_M[BUCKET] / 2

    def point(x: float, y: float, z: float) -> np.ndarray:
        return np.array([x, y, z]) + np.append(rng.normal(0.0, jitter_m, 2), 0.0)

    dig_start, dig_end = point(-6.0, 80.0, ground), point(-4.0, 52.0, ground)
    dump = point(26.0, 46.0, 11.0)
    return BucketPath(
        dig_start,
        dig_end,
        dig_end + np.array([1.0, -2.0, 11.0 - ground]),
        dump,
        dump + np.array([0.0, 0.0, -1.5]),
        np.array([0.0, -18.0]),
    )


def _smooth(p: float) -> float:
    return p * p * (3.0 - 2.0 * p)


def _swing(path: BucketPath, a: np.ndarray, b: np.ndarray, p: float) -> np.ndarray:
    """Along an arc about the pivot from ``a`` to ``b`` (polar angle and radius interpolated)."""
    da, db = a[:2] - path.pivot, b[:2] - path.pivot
    angle_a, angle_b = math.atan2(da[1], da[0]), math.atan2(db[1], db[0])
    angle = angle_a + (angle_b - angle_a) * p
    radius = np.hypot(*da) + (np.hypot(*db) - np.hypot(*da)) * p
    xy = path.pivot + radius * np.array([math.cos(angle), math.sin(angle)])
    return np.append(xy, a[2] + (b[2] - a[2]) * p)


def bucket_pose(
    cycle: CycleConfig, path: BucketPath, time_s: float
) -> tuple[np.ndarray, float]:
    """Bucket centre ``(X, Y, Z)`` metres and drawn tilt (degrees) at ``time_s``."""
    phase, progress = phase_at(cycle, time_s)
    p = _smooth(progress)
    name = PHASES[phase]
    if name == "pre-load swing":
        return _swing(path, path.dumped, path.dig_start, p), 0.0
    if name == "loading":
        return path.dig_start + (path.dig_end - path.dig_start) * p, 0.0
    if name == "hoisting":
        return path.dig_end + (path.hoisted - path.dig_end) * p, 0.0
    if name == "post-load swing":
        return _swing(path, path.hoisted, path.dump, p), 0.0
    return path.dump + (path.dumped - path.dump) * p, 8.0 * math.sin(math.pi * progress)


def _aim_tilts(rig: RigConfig, target: np.ndarray) -> tuple[float, float]:
    """Tilts (radians) that point both optical axes at ``target``'s foot ``(X, Y)``."""
    half = 0.5 * rig.baseline_m
    return (
        math.atan2(target[1], target[0] + half),
        math.atan2(target[1], half - target[0]),
    )


def _view(
    geometry: StereoGeometry, side: str, position: np.ndarray, height_m: float, aspect: float
) -> tuple[tuple[float, float], float, float] | None:
    """``(centre (u, v), depth, height_px)`` of an object centred at ``position`` (metres,
    relative to the cameras' plane) in one camera; None when it is behind or off the image."""
    to_camera = geometry.to_left_camera if side == "left" else geometry.to_right_camera
    intrinsics = geometry.left if side == "left" else geometry.right
    point = to_camera(position)
    depth = float(point[0, 2])
    if depth < 1.0:
        return None
    u, v = intrinsics.project(point)[0]
    height_px = intrinsics.fy * height_m / depth
    half_w = 0.5 * aspect * height_px
    if u + half_w < 0 or u - half_w > intrinsics.width or v + height_px < 0:
        return None
    if v - height_px > intrinsics.height:
        return None
    return (float(u), float(v)), depth, height_px


def _backdrop_line(
    geometry: StereoGeometry,
    side: str,
    distance_m: float,
    heights_m: np.ndarray,
    azimuths: np.ndarray,
) -> np.ndarray:
    """``(K, 2)`` image points, by increasing ``u``, of a far line: samples at ``distance_m``
    from the baseline mid-point at ``azimuths`` (radians from +Y toward +X) and ``heights_m``
    relative to the cameras. Points far outside the image are clamped (the line stays off it)."""
    points = np.stack(
        [distance_m * np.sin(azimuths), distance_m * np.cos(azimuths), heights_m], axis=1
    )
    to_camera = geometry.to_left_camera if side == "left" else geometry.to_right_camera
    intrinsics = geometry.left if side == "left" else geometry.right
    camera = to_camera(points)
    camera = camera[camera[:, 2] > 0.2 * distance_m]
    pixels = intrinsics.project(camera)
    width = intrinsics.width
    pixels[:, 0] = np.clip(pixels[:, 0], -width, 2 * width)
    pixels[:, 1] = np.clip(pixels[:, 1], -width, 2 * width)
    return pixels[np.argsort(pixels[:, 0], kind="stable")]


@dataclass(frozen=True)
class _Backdrop:
    formations: tuple[int, int]
    texture_seeds: tuple[int, int]
    azimuths: np.ndarray
    skyline_m: np.ndarray  # heights above the cameras of the skyline samples
    bench_m: np.ndarray  # heights above the cameras of the bench-edge samples
    lighting: Lighting


def _backdrop(rng: np.random.Generator, rig: RigConfig) -> _Backdrop:
    azimuths = np.radians(np.arange(-88.0, 88.1, 2.0))
    phase = rng.uniform(0, 2 * np.pi, 2)
    skyline = 24.0 + 8.0 * np.sin(3 * azimuths + phase[0]) + 4.0 * np.sin(7 * azimuths + phase[1])
    bench = np.zeros_like(azimuths)
    chosen = rng.choice(FORMATION_CLASS_IDS, size=2, replace=False)
    return _Backdrop(
        (int(chosen[0]), int(chosen[1])),
        (int(rng.integers(2**31 - 1)), int(rng.integers(2**31 - 1))),
        azimuths,
        skyline - rig.camera_height_m,
        bench - rig.camera_height_m,
        Lighting(gain=float(rng.uniform(0.9, 1.1)), contrast=float(rng.uniform(0.9, 1.1))),
    )


def _terrain(
    backdrop: _Backdrop, geometry: StereoGeometry, side: str, width: int, height: int
) -> tuple[tuple[TerrainRegion, ...], tuple[tuple[float, float], ...]]:
    """Terrain regions (far face, near floor below the bench edge) and the sky polygon."""
    big = float(3 * max(width, height))
    bench = _backdrop_line(geometry, side, 130.0, backdrop.bench_m, backdrop.azimuths)
    skyline = _backdrop_line(geometry, side, 600.0, backdrop.skyline_m, backdrop.azimuths)
    floor = tuple(map(tuple, bench.tolist())) + ((big, big), (-big, big))
    sky = tuple(map(tuple, skyline.tolist())) + ((big, -big), (-big, -big))
    regions = (
        TerrainRegion(backdrop.formations[0], backdrop.texture_seeds[0], None),
        TerrainRegion(backdrop.formations[1], backdrop.texture_seeds[1], floor),
    )
    return regions, sky


@dataclass(frozen=True)
class _Drawn:
    """An object in one frame: class, centre ``(X, Y, Z)`` metres (world), pose, colour."""

    class_id: int
    centre: np.ndarray
    mirror: bool
    colour_seed: int
    angle_deg: float = 0.0


def _placed(rng: np.random.Generator, cycle: CycleConfig) -> list[_Drawn]:
    """The standing objects, jittered, on the ground."""
    site = []
    for obj in cycle.site:
        xy = np.asarray(obj.ground_xy_m, float) + rng.normal(0.0, cycle.site_jitter_m, 2)
        centre = np.append(xy, OBJECT_HEIGHT_M[obj.class_id] / 2)
        site.append(_Drawn(obj.class_id, centre, obj.mirror, int(rng.integers(2**31 - 1))))
    return site


def cycle_frames(
    rig: RigConfig | None = None, cycle: CycleConfig | None = None, seed: int = 0
) -> Iterator[StereoSceneFrame]:
    """The frames of one cycle, drawn one at a time; the same for the same arguments."""
    rig = RigConfig() if rig is None else rig
    cycle = CycleConfig() if cycle is None else cycle
    rng = np.random.default_rng(seed)
    intrinsics = rig.intrinsics()
    path = bucket_path(rng, cycle.site_jitter_m)
    site = _placed(rng, cycle)
    backdrop = _backdrop(rng, rig)
    bucket_colour = int(rng.integers(2**31 - 1))
    for index, time_s in enumerate(frame_times(cycle)):
        frame_rng = np.random.default_rng([seed, index])
        bucket, bucket_angle = bucket_pose(cycle, path, float(time_s))
        aim, _ = bucket_pose(cycle, path, float(time_s) - cycle.aim_lag_s)
        tilts = _aim_tilts(rig, aim)
        geometry = StereoGeometry(rig.baseline_m, intrinsics, intrinsics, *tilts)
        objects = [*site, _Drawn(BUCKET, bucket, False, bucket_colour, bucket_angle)]
        views = {}
        noise_seeds = frame_rng.integers(2**31 - 1, size=2)
        for side, noise_seed in zip(("left", "right"), noise_seeds, strict=True):
            views[side] = _render_view(
                rig, cycle, geometry, side, objects, backdrop, int(noise_seed)
            )
        truths = tuple(
            TrueObject(
                k,
                obj.class_id,
                (float(obj.centre[0]), float(obj.centre[1]), float(obj.centre[2])),
                float(math.hypot(obj.centre[0], obj.centre[1])),
                views["left"][1][k],
                views["right"][1][k],
            )
            for k, obj in enumerate(objects)
        )
        noise = frame_rng.normal(0.0, rig.tilt_noise_rad, 2)
        tick = round(float(time_s) * cycle.frame_rate_hz)
        left_ns = cycle.start_ns + round(tick * _NS_PER_S / cycle.frame_rate_hz)
        right_ns = left_ns + cycle.right_skew_ns
        yield StereoSceneFrame(
            index=index,
            phase=PHASES[phase_at(cycle, float(time_s))[0]],
            time_s=float(time_s),
            left_stamp_ns=left_ns,
            right_stamp_ns=right_ns,
            left_tilt_stamp_ns=left_ns - cycle.tilt_lead_ns,
            right_tilt_stamp_ns=right_ns - cycle.tilt_lead_ns,
            left_tilt_rad=tilts[0],
            right_tilt_rad=tilts[1],
            left_tilt_measured_rad=float(tilts[0] + noise[0]),
            right_tilt_measured_rad=float(tilts[1] + noise[1]),
            objects=truths,
            left_image=views["left"][0],
            right_image=views["right"][0],
        )


def _render_view(
    rig: RigConfig,
    cycle: CycleConfig,
    geometry: StereoGeometry,
    side: str,
    objects: list[_Drawn],
    backdrop: _Backdrop,
    noise_seed: int,
) -> tuple[np.ndarray, dict[int, ViewTruth | None]]:
    """Draw one camera's view; returns the image and each object's :class:`ViewTruth`."""
    lift = np.array([0.0, 0.0, rig.camera_height_m])  # world -> relative to the cameras' plane
    seen: list[tuple[float, int, PlacedObject, tuple[float, float, float, float]]] = []
    for k, obj in enumerate(objects):
        aspect = ASPECT[obj.class_id]
        view = _view(geometry, side, obj.centre - lift, OBJECT_HEIGHT_M[obj.class_id], aspect)
        if view is None:
            continue
        (u, v), depth, height_px = view
        placed = PlacedObject(
            obj.class_id, (u, v), height_px, obj.mirror, obj.angle_deg, obj.colour_seed, 0.0
        )
        x, y = u + PIXEL_CENTRE_OFFSET, v + PIXEL_CENTRE_OFFSET  # K pixels -> annotation pixels
        half_w, half_h = 0.5 * aspect * height_px, 0.5 * height_px
        seen.append((depth, k, placed, (x - half_w, y - half_h, x + half_w, y + half_h)))
    seen.sort(key=lambda item: -item[0])  # painter's order: far first
    terrain, sky = _terrain(backdrop, geometry, side, rig.width, rig.height)
    layout = SceneLayout(
        terrain,
        tuple(placed for _, _, placed, _ in seen),
        sky,
        backdrop.lighting,
        Blur(),
        cycle.noise_sigma,
        noise_seed,
    )
    scene = render_scene(layout, rig.width, rig.height, filename=f"{side}.png")
    rows = {int(item): row for row, item in enumerate(scene.annotated_items)}
    truth: dict[int, ViewTruth | None] = {k: None for k in range(len(objects))}
    for slot, (depth, k, placed, box) in enumerate(seen):
        item = len(terrain) + slot
        row = rows.get(item)
        visible = None if row is None else tuple(float(c) for c in scene.annotation.boxes[row])
        truth[k] = ViewTruth(
            placed.centre_xy_px,
            depth,
            placed.height_px,
            box,
            visible,
            float(scene.visible_fraction[item]),
            bool(row is not None and scene.annotation.difficult[row]),
        )
    return scene.image, truth
