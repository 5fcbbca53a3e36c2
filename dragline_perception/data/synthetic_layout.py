"""What a synthetic scene holds, as plain data, and a random sampler of such scenes.

A :class:`SceneLayout` says everything the renderer needs and nothing it computes: terrain
regions (formation class, texture seed, polygon), the objects in back-to-front order (class,
centre, height, pose, colour seed), sky, lighting, blur and sensor noise. Rendering a layout
is deterministic (:func:`dragline_perception.data.synthetic.render_layout`), so a stereo
generator can render one layout from two viewpoints by shifting the objects (for instance
with :func:`dataclasses.replace`) and a test can build a layout by hand.

All positions and sizes are pixels in the image frame: origin at the top-left corner, x to
the right, y down.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dragline_perception.data.synthetic_sprites import ASPECT
from dragline_perception.detection.classes import FORMATIONS, class_id

__all__ = [
    "OBJECT_CLASS_IDS",
    "FORMATION_CLASS_IDS",
    "Blur",
    "Lighting",
    "PlacedObject",
    "SceneConfig",
    "SceneLayout",
    "TerrainRegion",
    "sample_layout",
]

Polygon = tuple[tuple[float, float], ...]

#: class ids of the formations (terrain) and of the drawn objects (equipment and Human).
FORMATION_CLASS_IDS: tuple[int, ...] = tuple(class_id(name) for name in FORMATIONS)
OBJECT_CLASS_IDS: tuple[int, ...] = tuple(sorted(ASPECT))


@dataclass(frozen=True)
class SceneConfig:
    """The knobs of :func:`sample_layout`. Image size is passed apart (it is not a knob).

    Attributes:
        min_objects, max_objects: equipment and people per scene, inclusive range; classes
            are drawn uniformly (with replacement) from the eight equipment classes and Human.
        formation_count_weights: relative probability of 1, 2 and 3 formation regions;
            formation classes are drawn uniformly without replacement.
        min_height_fraction, max_height_fraction: object height as a fraction of image
            height, drawn log-uniformly (wide machines are capped to fit the image width).
        max_outside_fraction: share of an object's width (height) that may lie outside the
            image (it is then truncated).
        occlusion_probability: chance that an object is placed over an earlier one.
        mirror_probability: chance that an object faces left.
        max_tilt_deg: objects are tilted uniformly in +-this, degrees.
        colour_jitter: relative std of each object's shade and hue shift.
        sky_probability: chance of a sky band above a horizon (not labelled).
        blur_probability: chance of blur, Gaussian (2/3) or motion (1/3).
        noise_probability, max_noise_sigma: chance and largest std (grey levels) of sensor
            noise.
        gradient_probability: chance of a linear lighting gradient across the image.
        min_visible_fraction: an object with less of its drawn pixels visible is marked
            difficult (objects with no visible pixel are dropped).
        min_formation_fraction: a formation region covering less of the image is marked
            difficult (regions with no visible pixel are dropped).
    """

    min_objects: int = 1
    max_objects: int = 4
    formation_count_weights: tuple[float, float, float] = (0.15, 0.3, 0.55)
    min_height_fraction: float = 0.12
    max_height_fraction: float = 0.70
    max_outside_fraction: float = 0.2
    occlusion_probability: float = 0.3
    mirror_probability: float = 0.5
    max_tilt_deg: float = 8.0
    colour_jitter: float = 0.08
    sky_probability: float = 0.3
    blur_probability: float = 0.3
    noise_probability: float = 0.8
    max_noise_sigma: float = 6.0
    gradient_probability: float = 0.5
    min_visible_fraction: float = 0.4
    min_formation_fraction: float = 0.04

    def __post_init__(self) -> None:
        if not 0 <= self.min_objects <= self.max_objects <= 200:
            raise ValueError(
                f"need 0 <= min_objects <= max_objects <= 200, got "
                f"{self.min_objects}..{self.max_objects}"
            )
        if not 0 < self.min_height_fraction <= self.max_height_fraction <= 1:
            raise ValueError(
                f"need 0 < min_height_fraction <= max_height_fraction <= 1, got "
                f"{self.min_height_fraction}..{self.max_height_fraction}"
            )
        weights = np.asarray(self.formation_count_weights, dtype=float)
        if weights.shape != (3,) or np.any(weights < 0) or weights.sum() <= 0:
            raise ValueError(f"formation_count_weights must be 3 weights >= 0, got {weights}")


@dataclass(frozen=True)
class TerrainRegion:
    """One formation region, painted in list order (later regions cover earlier ones).

    Attributes:
        class_id: a formation class id.
        texture_seed: seed of its texture.
        polygon: ``(x, y)`` vertices in pixels; ``None`` covers the whole image.
    """

    class_id: int
    texture_seed: int
    polygon: Polygon | None = None


@dataclass(frozen=True)
class PlacedObject:
    """One piece of equipment or a person.

    Attributes:
        class_id: an equipment or Human class id.
        centre_xy_px: image position of the centre of the silhouette's frame, pixels.
        height_px: frame height, pixels (the drawn silhouette fills about this height).
        mirror: faces left instead of right.
        angle_deg: tilt, degrees, positive clockwise on screen.
        colour_seed: seed of the shade and hue shift of its palette.
        colour_jitter: relative std of that shift.
    """

    class_id: int
    centre_xy_px: tuple[float, float]
    height_px: float
    mirror: bool = False
    angle_deg: float = 0.0
    colour_seed: int = 0
    colour_jitter: float = 0.0


@dataclass(frozen=True)
class Lighting:
    """Global lighting applied after drawing, per pixel ``v`` in grey levels per channel:
    ``((v - 128) * contrast + 128) * gain * channel`` times a linear gradient factor.

    Attributes:
        gain: overall brightness factor.
        contrast: contrast factor about mid grey.
        temperature: warm (> 0) or cool (< 0) tint; red is scaled by ``1 + t``, blue by
            ``1 - t``.
        gradient: the gradient factor runs from ``1 - gradient`` to ``1 + gradient`` across
            the image (0: none).
        gradient_angle_deg: the direction it brightens towards, degrees from +x towards +y.
    """

    gain: float = 1.0
    contrast: float = 1.0
    temperature: float = 0.0
    gradient: float = 0.0
    gradient_angle_deg: float = 0.0


@dataclass(frozen=True)
class Blur:
    """Blur applied after lighting: ``kind`` is ``"none"``, ``"gaussian"`` (``size_px`` is the
    standard deviation) or ``"motion"`` (``size_px`` is the streak length along
    ``angle_deg``)."""

    kind: str = "none"
    size_px: float = 0.0
    angle_deg: float = 0.0


@dataclass(frozen=True)
class SceneLayout:
    """Everything that is drawn in one scene.

    Attributes:
        terrain: formation regions, the first usually covering the whole image.
        objects: equipment and people in back-to-front (painting) order.
        sky: polygon of the sky above the horizon, pixels, or ``None``.
        lighting, blur: global effects.
        noise_sigma: std of the sensor noise, grey levels (uniform noise of that std).
        noise_seed: seed of the sensor noise.
    """

    terrain: tuple[TerrainRegion, ...]
    objects: tuple[PlacedObject, ...] = ()
    sky: Polygon | None = None
    lighting: Lighting = field(default_factory=Lighting)
    blur: Blur = field(default_factory=Blur)
    noise_sigma: float = 0.0
    noise_seed: int = 0


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**31 - 1))


def _wavy_line(rng: np.random.Generator, length: float, level: float, amplitude: float):
    """``(K, 2)`` samples ``(s, level + waves(s))`` of a wavy line for ``s`` in [-1, length+1]."""
    s = np.linspace(-1.0, length + 1.0, 25)
    phase, wavelength = rng.uniform(0, 2 * np.pi), rng.uniform(0.4, 1.2) * length
    slope = rng.uniform(-0.25, 0.25)
    offset = amplitude * np.sin(2 * np.pi * s / wavelength + phase) + slope * (s - length / 2)
    offset += rng.normal(0.0, amplitude * 0.15, s.shape)
    return np.stack([s, level + offset], axis=1)


def _below(line: np.ndarray, width: float, height: float, vertical: bool) -> Polygon:
    """Close a wavy line into the polygon on its far side (below it, or right of it)."""
    if vertical:  # the line runs down the image: s is y, the level is x
        line = line[:, ::-1]
        corners = [(width + 1.0, height + 1.0), (width + 1.0, -1.0)]
    else:
        corners = [(width + 1.0, height + 1.0), (-1.0, height + 1.0)]
    return tuple((float(x), float(y)) for x, y in line) + tuple(corners)


def _blob(rng: np.random.Generator, width: int, height: int) -> Polygon:
    """An irregular closed polygon (a spoil pile, an outcrop) well inside the image."""
    centre = rng.uniform((0.3 * width, 0.35 * height), (0.7 * width, 0.75 * height))
    radii = rng.uniform(0.2, 0.35) * np.array([width, height]) * rng.uniform(0.8, 1.25, 2)
    angles = np.linspace(0, 2 * np.pi, 18, endpoint=False)
    wobble = 1.0 + 0.25 * np.sin(3 * angles + rng.uniform(0, 2 * np.pi)) + rng.normal(0, 0.05, 18)
    points = centre + np.stack([np.cos(angles), np.sin(angles)], 1) * radii * wobble[:, None]
    return tuple((float(x), float(y)) for x, y in points)


def _sample_terrain(rng: np.random.Generator, width: int, height: int, config: SceneConfig):
    weights = np.asarray(config.formation_count_weights, dtype=float)
    count = int(rng.choice(3, p=weights / weights.sum())) + 1
    classes = rng.choice(FORMATION_CLASS_IDS, size=count, replace=False)
    polygons: list[Polygon | None] = [None]
    vertical = rng.random() < 0.3
    length, across = (height, width) if vertical else (width, height)
    amplitude = rng.uniform(0.02, 0.08) * across
    if count == 2:
        level = rng.uniform(0.35, 0.65) * across
        polygons.append(_below(_wavy_line(rng, length, level, amplitude), width, height, vertical))
    elif count == 3 and rng.random() < 0.6:
        for low, high in ((0.2, 0.42), (0.6, 0.82)):
            line = _wavy_line(rng, length, rng.uniform(low, high) * across, amplitude)
            polygons.append(_below(line, width, height, vertical))
    elif count == 3:
        level = rng.uniform(0.35, 0.65) * across
        polygons.append(_below(_wavy_line(rng, length, level, amplitude), width, height, vertical))
        polygons.append(_blob(rng, width, height))
    return tuple(
        TerrainRegion(int(c), _seed(rng), p) for c, p in zip(classes, polygons, strict=True)
    )


def _sample_objects(rng: np.random.Generator, width: int, height: int, config: SceneConfig):
    count = int(rng.integers(config.min_objects, config.max_objects + 1))
    log_low, log_high = np.log(config.min_height_fraction), np.log(config.max_height_fraction)
    placed: list[PlacedObject] = []
    for _ in range(count):
        cls = int(rng.choice(OBJECT_CLASS_IDS))
        aspect = ASPECT[cls]
        h = min(np.exp(rng.uniform(log_low, log_high)) * height, 0.95 * width / aspect)
        half = np.array([aspect * h / 2, h / 2])
        lo = half * (1 - 2 * config.max_outside_fraction)
        hi = np.array([width, height]) - lo
        if placed and rng.random() < config.occlusion_probability:
            other = placed[int(rng.integers(len(placed)))]
            centre = np.asarray(other.centre_xy_px) + rng.normal(0, 0.35, 2) * (
                half + ASPECT[other.class_id] * other.height_px / 2
            )
        else:
            centre = rng.uniform(np.minimum(lo, hi), np.maximum(lo, hi))
        centre = np.where(lo < hi, np.clip(centre, lo, hi), np.array([width, height]) / 2)
        placed.append(
            PlacedObject(
                class_id=cls,
                centre_xy_px=(float(centre[0]), float(centre[1])),
                height_px=float(h),
                mirror=bool(rng.random() < config.mirror_probability),
                angle_deg=float(rng.uniform(-config.max_tilt_deg, config.max_tilt_deg)),
                colour_seed=_seed(rng),
                colour_jitter=config.colour_jitter,
            )
        )
    # Painter's order: the lower an object stands in the image, the nearer it is.
    return tuple(sorted(placed, key=lambda o: o.centre_xy_px[1] + o.height_px / 2))


def _sample_effects(rng: np.random.Generator, config: SceneConfig) -> tuple[Lighting, Blur]:
    gradient = rng.uniform(0.1, 0.35) if rng.random() < config.gradient_probability else 0.0
    lighting = Lighting(
        gain=float(rng.uniform(0.65, 1.25)),
        contrast=float(rng.uniform(0.75, 1.2)),
        temperature=float(rng.uniform(-0.12, 0.12)),
        gradient=float(gradient),
        gradient_angle_deg=float(rng.uniform(0, 360)),
    )
    blur = Blur()
    if rng.random() < config.blur_probability:
        if rng.random() < 2 / 3:
            blur = Blur("gaussian", float(rng.uniform(0.5, 1.5)))
        else:
            blur = Blur("motion", float(rng.uniform(3, 9)), float(rng.uniform(0, 180)))
    return lighting, blur


def sample_layout(
    rng: np.random.Generator, width: int, height: int, config: SceneConfig | None = None
) -> SceneLayout:
    """Draw a random scene layout for a ``width`` x ``height`` pixel image.

    1-3 formation regions (split by wavy boundaries, or a band and a blob), an optional sky,
    ``config.min_objects``..``config.max_objects`` equipment and people with random class,
    scale, position (sometimes over an earlier object), mirror, tilt and colour, then random
    lighting, blur and noise. Every random number comes from ``rng``.
    """
    config = SceneConfig() if config is None else config
    terrain = _sample_terrain(rng, width, height, config)
    sky = None
    if rng.random() < config.sky_probability:
        horizon = _wavy_line(rng, width, rng.uniform(0.08, 0.3) * height, 0.02 * height)
        sky = tuple((float(x), float(y)) for x, y in horizon) + ((width + 1.0, -1.0), (-1.0, -1.0))
    objects = _sample_objects(rng, width, height, config)
    lighting, blur = _sample_effects(rng, config)
    noisy = rng.random() < config.noise_probability
    noise_sigma = float(rng.uniform(1.0, config.max_noise_sigma)) if noisy else 0.0
    return SceneLayout(terrain, objects, sky, lighting, blur, noise_sigma, _seed(rng))
