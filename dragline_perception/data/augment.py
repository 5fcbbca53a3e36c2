"""Training-time augmentations that move the boxes with the pixels (thesis 4.3.2).

Every transform is a pure function ``(image, boxes, labels, rng, **params) -> (image, boxes,
labels)``: ``image`` is an RGB ``(H, W, 3)`` uint8 array, ``boxes`` ``(N, 4)`` float64 pixel
``xmin, ymin, xmax, ymax`` in the continuous convention of
:mod:`dragline_perception.data.annotations` (pixel ``(row i, column j)`` covers ``[j, j+1) x
[i, i+1)``), ``labels`` ``(N,)`` int64. Inputs are never modified; ``N = 0`` works everywhere.
Deterministic transforms accept ``rng=None``.

Box rule after a geometric transform (:func:`clip_and_drop`): the transformed box is clipped to
the output image; it is dropped if the clipped area is below ``min_area_fraction`` (default
0.25) of its area before clipping, or if the clipped width or height is below ``min_size``
(default 1 px). :func:`random_crop` uses SSD's rule instead (see there).

Sizes: rotate, scale and translate keep the input size (the detector takes a fixed input size
later); the crops return the crop's size (the detector's resize follows).

Thesis 4.3.2: each training iteration picks 0, 1 or 2 methods at random from a finite set and
applies them to all images of the batch "to varying extents"; :class:`AugmentationPolicy` does
that. The best model ("Model 2", thesis 4.5) used only horizontal flips, random crops and
salt-and-pepper noise, the policy's default.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypedDict

import cv2
import numpy as np

from dragline_perception.errors import PerceptionError

__all__ = [
    "AUGMENTATIONS",
    "MODEL_2",
    "AugmentationConfig",
    "AugmentationError",
    "AugmentationPolicy",
    "clip_and_drop",
    "crop",
    "hflip",
    "lighting",
    "random_crop",
    "rotate",
    "salt_and_pepper",
    "scale",
    "translate",
    "vflip",
]

Sample = tuple[np.ndarray, np.ndarray, np.ndarray]
"""``(image (H, W, 3) uint8, boxes (N, 4) float64 pixels, labels (N,) int64)``."""

Fill = tuple[int, int, int]


class AugmentationError(PerceptionError, ValueError):
    """A malformed sample, an impossible parameter or an unknown augmentation name."""


def _checked(image: np.ndarray, boxes: np.ndarray, labels: np.ndarray) -> Sample:
    """The sample with boxes as ``(N, 4)`` float64 and labels as ``(N,)`` int64 (copies)."""
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise AugmentationError(
            f"image must be an (H, W, 3) uint8 RGB array, got {image.dtype} {image.shape}"
        )
    boxes = np.array(boxes, dtype=np.float64).reshape(-1, 4)
    labels = np.array(labels, dtype=np.int64).reshape(-1)
    if len(boxes) != len(labels):
        raise AugmentationError(f"{len(boxes)} boxes but {len(labels)} labels")
    return image, boxes, labels


def _area(boxes: np.ndarray) -> np.ndarray:
    """``(N,)`` areas in px^2 of ``(N, 4)`` boxes; inverted boxes count as 0."""
    widths = np.clip(boxes[:, 2] - boxes[:, 0], 0.0, None)
    heights = np.clip(boxes[:, 3] - boxes[:, 1], 0.0, None)
    return widths * heights


def clip_and_drop(
    boxes: np.ndarray,
    labels: np.ndarray,
    width: int,
    height: int,
    *,
    min_area_fraction: float = 0.25,
    min_size: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Clip ``(N, 4)`` pixel boxes to ``[0, width] x [0, height]`` and drop the lost ones.

    A box is kept when its clipped area is at least ``min_area_fraction`` times its area before
    clipping and its clipped width and height are both at least ``min_size`` pixels.

    Returns:
        ``(boxes (M, 4) float64, labels (M,) int64)``, ``M <= N``, in input order.
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    labels = np.asarray(labels, dtype=np.int64).reshape(-1)
    clipped = np.clip(boxes, 0.0, [width, height, width, height])
    before = _area(boxes)
    keep = (
        (before > 0.0)
        & (_area(clipped) >= min_area_fraction * before)
        & (clipped[:, 2] - clipped[:, 0] >= min_size)
        & (clipped[:, 3] - clipped[:, 1] >= min_size)
    )
    return clipped[keep], labels[keep]


def _warp(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    matrix: np.ndarray,
    fill: Fill,
    min_area_fraction: float,
    min_size: float,
) -> Sample:
    """Apply the ``(2, 3)`` affine map ``u' = A u + t`` (continuous pixel coordinates).

    The image is resampled bilinearly at its own size, uncovered pixels take ``fill``. Each box
    becomes the axis-aligned box enclosing its four mapped corners (exact when ``A`` is
    diagonal), then :func:`clip_and_drop`.
    """
    height, width = image.shape[:2]
    # OpenCV puts pixel centres at integer coordinates: u = i + 0.5, so i' = A i + A/2 + t - 1/2.
    pixel_matrix = matrix.copy()
    pixel_matrix[:, 2] = matrix[:, :2] @ np.array([0.5, 0.5]) + matrix[:, 2] - 0.5
    warped = cv2.warpAffine(
        image,
        pixel_matrix,
        (width, height),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=tuple(float(value) for value in fill),
    )
    corners = boxes[:, [[0, 1], [2, 1], [2, 3], [0, 3]]]  # (N, 4 corners, xy)
    mapped = corners @ matrix[:, :2].T + matrix[:, 2]
    enclosing = np.concatenate([mapped.min(axis=1), mapped.max(axis=1)], axis=1)
    kept_boxes, kept_labels = clip_and_drop(
        enclosing, labels, width, height, min_area_fraction=min_area_fraction, min_size=min_size
    )
    return warped, kept_boxes, kept_labels


def rotate(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator | None = None,
    *,
    angle_deg: float,
    fill: Fill = (0, 0, 0),
    min_area_fraction: float = 0.25,
    min_size: float = 1.0,
) -> Sample:
    """Rotate by ``angle_deg`` degrees about the image centre, keeping the ``(H, W)`` size.

    Positive angles turn the picture counter-clockwise as displayed (OpenCV's convention; the
    thesis's eq. 4.5 is the clockwise form, the sampled angles are symmetric anyway). Corners
    leaving the frame are cut off, uncovered corners take ``fill``.

    Boxes: the standard enclosing-box approximation, i.e. the axis-aligned box around the four
    rotated corners, then :func:`clip_and_drop`. It contains the rotated object but
    over-estimates it: a ``w x h`` box becomes ``(w|cos| + h|sin|) x (w|sin| + h|cos|)``, so a
    square grows by a factor ``1 + |sin 2 angle|`` in area (+50 % at 15 deg, x2 at 45 deg), and
    the object itself (rarely a full rectangle) fills even less of it.
    """
    image, boxes, labels = _checked(image, boxes, labels)
    height, width = image.shape[:2]
    theta = math.radians(angle_deg)
    cos, sin = math.cos(theta), math.sin(theta)
    cx, cy = width / 2.0, height / 2.0
    matrix = np.array([[cos, sin, cx - cos * cx - sin * cy], [-sin, cos, cy + sin * cx - cos * cy]])
    return _warp(image, boxes, labels, matrix, fill, min_area_fraction, min_size)


def scale(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator | None = None,
    *,
    factor: float,
    factor_y: float | None = None,
    fill: Fill = (0, 0, 0),
    min_area_fraction: float = 0.25,
    min_size: float = 1.0,
) -> Sample:
    """Resize by ``factor`` (``factor_y`` for rows, default the same) about the image centre.

    The output keeps the input ``(H, W)``: zooming in (factor > 1) is a centre crop of the
    enlarged picture, zooming out a centred shrunken picture padded with ``fill``. Done as one
    affine resampling ``u' = s (u - c) + c`` (thesis eq. 4.2), which is what resize-then-crop/pad
    gives, without the half-pixel shift of an integer crop offset. Boxes map exactly, then
    :func:`clip_and_drop`.
    """
    image, boxes, labels = _checked(image, boxes, labels)
    sx = float(factor)
    sy = sx if factor_y is None else float(factor_y)
    if not (sx > 0.0 and sy > 0.0):
        raise AugmentationError(f"scale factors must be positive, got {sx}, {sy}")
    height, width = image.shape[:2]
    cx, cy = width / 2.0, height / 2.0
    matrix = np.array([[sx, 0.0, (1.0 - sx) * cx], [0.0, sy, (1.0 - sy) * cy]])
    return _warp(image, boxes, labels, matrix, fill, min_area_fraction, min_size)


def translate(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator | None = None,
    *,
    dx: float,
    dy: float,
    fill: Fill = (0, 0, 0),
    min_area_fraction: float = 0.25,
    min_size: float = 1.0,
) -> Sample:
    """Shift the picture by ``dx`` pixels right and ``dy`` pixels down (thesis eq. 4.7).

    Keeps the ``(H, W)`` size; the uncovered border takes ``fill``. Integer shifts are exact,
    fractional ones are resampled bilinearly. Boxes shift by ``(dx, dy)``, then
    :func:`clip_and_drop`.
    """
    image, boxes, labels = _checked(image, boxes, labels)
    matrix = np.array([[1.0, 0.0, float(dx)], [0.0, 1.0, float(dy)]])
    return _warp(image, boxes, labels, matrix, fill, min_area_fraction, min_size)


def hflip(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator | None = None,
) -> Sample:
    """Mirror left-right (thesis eq. 4.8 for the x axis): ``x -> W - x``, exact."""
    image, boxes, labels = _checked(image, boxes, labels)
    width = image.shape[1]
    flipped = np.column_stack([width - boxes[:, 2], boxes[:, 1], width - boxes[:, 0], boxes[:, 3]])
    return np.ascontiguousarray(image[:, ::-1]), flipped.reshape(-1, 4), labels


def vflip(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator | None = None,
) -> Sample:
    """Mirror top-bottom: ``y -> H - y``, exact."""
    image, boxes, labels = _checked(image, boxes, labels)
    height = image.shape[0]
    flipped = np.column_stack(
        [boxes[:, 0], height - boxes[:, 3], boxes[:, 2], height - boxes[:, 1]]
    )
    return np.ascontiguousarray(image[::-1]), flipped.reshape(-1, 4), labels


def lighting(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator | None = None,
    *,
    brightness: float = 0.0,
    contrast: float = 1.0,
    gamma: float = 1.0,
    gain: Sequence[float] = (1.0, 1.0, 1.0),
) -> Sample:
    """Photometric change; boxes and labels pass through.

    With ``v = image / 255``: ``v <- v ** gamma``, then ``v <- v * gain`` (per RGB channel), then
    ``v <- (v - mean(v)) * contrast + mean(v)`` (mean over the whole image), then
    ``v <- v + brightness`` (a fraction of full scale, e.g. 0.1 = +25.5 levels); the result is
    rounded and clipped to 0..255. The defaults are the identity.
    """
    image, boxes, labels = _checked(image, boxes, labels)
    if gamma <= 0.0 or len(gain) != 3:
        raise AugmentationError(f"need gamma > 0 and three gains, got {gamma} and {gain}")
    values = image.astype(np.float64) / 255.0
    values = values**gamma * np.asarray(gain, dtype=np.float64).reshape(1, 1, 3)
    mean = values.mean() if values.size else 0.0
    values = (values - mean) * contrast + mean + brightness
    out = np.clip(np.rint(values * 255.0), 0, 255).astype(np.uint8)
    return out, boxes, labels


def salt_and_pepper(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    *,
    amount: float = 0.02,
    salt_fraction: float = 0.5,
) -> Sample:
    """Impulse noise: each pixel independently, with probability ``amount``, becomes white
    (255 in all channels, with probability ``salt_fraction``) or black (0).

    The thesis names salt-and-pepper noise (4.3.2, and in Model 2) but the noise equation it
    gives (printed as (4.1), cited in the text as (3.1)) is additive noise ``x + n sqrt(var(x))
    + mean``, not impulse noise, and it states no amounts; this is the usual impulse model.
    Boxes and labels pass through.
    """
    image, boxes, labels = _checked(image, boxes, labels)
    if not (0.0 <= amount <= 1.0 and 0.0 <= salt_fraction <= 1.0):
        raise AugmentationError(f"amount {amount} and salt_fraction {salt_fraction} not in [0, 1]")
    height, width = image.shape[:2]
    hit = rng.random((height, width)) < amount
    salt = rng.random((height, width)) < salt_fraction
    out = image.copy()
    out[hit & salt] = 255
    out[hit & ~salt] = 0
    return out, boxes, labels


def crop(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator | None = None,
    *,
    x0: int,
    y0: int,
    width: int,
    height: int,
    min_size: float = 1.0,
) -> Sample:
    """Cut out the ``width x height`` pixel window at column ``x0``, row ``y0``.

    SSD's box rule: a box is kept when its centre lies in ``[x0, x0+width) x [y0, y0+height)``;
    it is clipped to the window and shifted by ``(-x0, -y0)``; a kept box whose clipped width or
    height is below ``min_size`` px is dropped too. Returns the ``(height, width, 3)`` window.
    """
    image, boxes, labels = _checked(image, boxes, labels)
    full_height, full_width = image.shape[:2]
    if not (0 <= x0 and 0 <= y0 and width >= 1 and height >= 1):
        raise AugmentationError(f"bad crop window x0={x0} y0={y0} {width}x{height}")
    if x0 + width > full_width or y0 + height > full_height:
        raise AugmentationError(
            f"crop window x0={x0} y0={y0} {width}x{height} exceeds the "
            f"{full_width}x{full_height} image"
        )
    cx = (boxes[:, 0] + boxes[:, 2]) / 2.0
    cy = (boxes[:, 1] + boxes[:, 3]) / 2.0
    inside = (cx >= x0) & (cx < x0 + width) & (cy >= y0) & (cy < y0 + height)
    shifted = boxes[inside] - np.array([x0, y0, x0, y0], dtype=np.float64)
    clipped = np.clip(shifted, 0.0, [width, height, width, height])
    big = (clipped[:, 2] - clipped[:, 0] >= min_size) & (clipped[:, 3] - clipped[:, 1] >= min_size)
    window = np.ascontiguousarray(image[y0 : y0 + height, x0 : x0 + width])
    return window, clipped[big], labels[inside][big]


def random_crop(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    *,
    area_range: tuple[float, float] = (0.3, 1.0),
    aspect_range: tuple[float, float] = (0.5, 2.0),
    max_tries: int = 10,
    min_size: float = 1.0,
) -> Sample:
    """SSD-style random crop with :func:`crop`'s centre rule; the output has the crop's size.

    Each try draws an area fraction ``a ~ U(area_range)`` of the image and an aspect
    ``r = w / h`` log-uniform in ``aspect_range``, sets ``w = sqrt(a W H r)``,
    ``h = sqrt(a W H / r)`` (rounded, clamped to ``1..W`` and ``1..H``) and a uniform position.
    A try succeeds when at least one box survives (any crop succeeds for an image without
    boxes). After ``max_tries`` failures the input comes back unchanged (as copies).
    """
    image, boxes, labels = _checked(image, boxes, labels)
    full_height, full_width = image.shape[:2]
    low_area, high_area = area_range
    low_aspect, high_aspect = aspect_range
    if not (0.0 < low_area <= high_area <= 1.0 and 0.0 < low_aspect <= high_aspect):
        raise AugmentationError(f"bad area_range {area_range} or aspect_range {aspect_range}")
    for _ in range(max_tries):
        area = rng.uniform(low_area, high_area) * full_width * full_height
        aspect = math.exp(rng.uniform(math.log(low_aspect), math.log(high_aspect)))
        width = int(min(max(round(math.sqrt(area * aspect)), 1), full_width))
        height = int(min(max(round(math.sqrt(area / aspect)), 1), full_height))
        x0 = int(rng.integers(0, full_width - width + 1))
        y0 = int(rng.integers(0, full_height - height + 1))
        window, kept_boxes, kept_labels = crop(
            image, boxes, labels, x0=x0, y0=y0, width=width, height=height, min_size=min_size
        )
        if len(kept_boxes) or not len(boxes):
            return window, kept_boxes, kept_labels
    return image.copy(), boxes, labels


@dataclass(frozen=True)
class AugmentationConfig:
    """How strongly the registry's random augmentations vary (the thesis gives no numbers).

    Attributes:
        max_rotation_deg: rotate angle ~ U(-max, +max) degrees.
        scale_range: scale factor ~ U(low, high), isotropic.
        max_translation_fraction: dx ~ U(+-f W), dy ~ U(+-f H) pixels.
        max_brightness: lighting brightness ~ U(+-b), fraction of full scale.
        contrast_range, gamma_range: lighting contrast and gamma ~ U(low, high).
        gain_range: lighting gain ~ U(low, high), drawn per RGB channel.
        noise_amount_range: salt_and_pepper fraction of pixels ~ U(low, high).
        crop_area_range, crop_aspect_range, crop_max_tries: passed to :func:`random_crop`.
        fill: RGB border colour for rotate, scale and translate.
        min_area_fraction, min_size: :func:`clip_and_drop`'s rule (``min_size`` also for crops).
    """

    max_rotation_deg: float = 15.0
    scale_range: tuple[float, float] = (0.8, 1.25)
    max_translation_fraction: float = 0.1
    max_brightness: float = 0.1
    contrast_range: tuple[float, float] = (0.8, 1.2)
    gamma_range: tuple[float, float] = (0.8, 1.25)
    gain_range: tuple[float, float] = (0.9, 1.1)
    noise_amount_range: tuple[float, float] = (0.005, 0.03)
    crop_area_range: tuple[float, float] = (0.3, 1.0)
    crop_aspect_range: tuple[float, float] = (0.5, 2.0)
    crop_max_tries: int = 10
    fill: Fill = (0, 0, 0)
    min_area_fraction: float = 0.25
    min_size: float = 1.0

    def __post_init__(self) -> None:
        ranges = {
            name: value
            for name, value in vars(self).items()
            if name.endswith("_range") and not value[0] <= value[1]
        }
        if ranges:
            raise AugmentationError(f"ranges must be (low, high) with low <= high: {ranges}")
        if self.scale_range[0] <= 0.0 or self.gamma_range[0] <= 0.0:
            raise AugmentationError("scale_range and gamma_range must be positive")


RandomAugmentation = Callable[
    [np.ndarray, np.ndarray, np.ndarray, np.random.Generator, AugmentationConfig], Sample
]
"""``(image, boxes, labels, rng, config) -> (image, boxes, labels)`` with drawn parameters."""


class _WarpOptions(TypedDict):
    fill: Fill
    min_area_fraction: float
    min_size: float


def _warp_options(config: AugmentationConfig) -> _WarpOptions:
    return _WarpOptions(
        fill=config.fill, min_area_fraction=config.min_area_fraction, min_size=config.min_size
    )


def _random_rotate(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    config: AugmentationConfig,
) -> Sample:
    angle = rng.uniform(-config.max_rotation_deg, config.max_rotation_deg)
    return rotate(image, boxes, labels, rng, angle_deg=angle, **_warp_options(config))


def _random_scale(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    config: AugmentationConfig,
) -> Sample:
    factor = rng.uniform(*config.scale_range)
    return scale(image, boxes, labels, rng, factor=factor, **_warp_options(config))


def _random_translate(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    config: AugmentationConfig,
) -> Sample:
    height, width = np.shape(image)[:2]
    limit = config.max_translation_fraction
    dx, dy = rng.uniform(-limit, limit, size=2) * (width, height)
    return translate(image, boxes, labels, rng, dx=dx, dy=dy, **_warp_options(config))


def _random_hflip(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    config: AugmentationConfig,
) -> Sample:
    return hflip(image, boxes, labels, rng)


def _random_vflip(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    config: AugmentationConfig,
) -> Sample:
    return vflip(image, boxes, labels, rng)


def _random_lighting(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    config: AugmentationConfig,
) -> Sample:
    return lighting(
        image,
        boxes,
        labels,
        rng,
        brightness=rng.uniform(-config.max_brightness, config.max_brightness),
        contrast=rng.uniform(*config.contrast_range),
        gamma=rng.uniform(*config.gamma_range),
        gain=rng.uniform(*config.gain_range, size=3),
    )


def _random_noise(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    config: AugmentationConfig,
) -> Sample:
    amount = rng.uniform(*config.noise_amount_range)
    return salt_and_pepper(image, boxes, labels, rng, amount=amount)


def _random_crop(
    image: np.ndarray,
    boxes: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    config: AugmentationConfig,
) -> Sample:
    return random_crop(
        image,
        boxes,
        labels,
        rng,
        area_range=config.crop_area_range,
        aspect_range=config.crop_aspect_range,
        max_tries=config.crop_max_tries,
        min_size=config.min_size,
    )


AUGMENTATIONS: dict[str, RandomAugmentation] = {
    "random_crop": _random_crop,
    "scale": _random_scale,
    "rotate": _random_rotate,
    "translate": _random_translate,
    "hflip": _random_hflip,
    "vflip": _random_vflip,
    "lighting": _random_lighting,
    "salt_and_pepper": _random_noise,
}
"""Random augmentations by name, in the fixed order :meth:`AugmentationPolicy.apply` uses:
crop and geometry first, then lighting, then noise (so no later warp blurs the impulses)."""

MODEL_2: tuple[str, ...] = ("hflip", "random_crop", "salt_and_pepper")
"""The thesis's best model's augmentations (4.5): horizontal flips, random crops, noise."""


def _in_order(names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` sorted into registry order; unknown or repeated names raise."""
    unknown = [name for name in names if name not in AUGMENTATIONS]
    if unknown:
        raise AugmentationError(
            f"unknown augmentation(s) {unknown}; known: {', '.join(AUGMENTATIONS)}"
        )
    if len(set(names)) != len(names):
        raise AugmentationError(f"augmentation names repeat: {list(names)}")
    order = list(AUGMENTATIONS)
    return tuple(sorted(names, key=order.index))


@dataclass(frozen=True)
class AugmentationPolicy:
    """Which augmentations a training run draws from, and how many per batch (thesis 4.3.2).

    Attributes:
        enabled: names from :data:`AUGMENTATIONS`; default :data:`MODEL_2`.
        max_per_batch: at most this many per batch (the thesis: 0, 1 or 2); capped at
            ``len(enabled)``.
        config: parameter ranges of the random augmentations.

    Use: ``names = policy.choose(rng)`` once per batch, then ``policy.apply(names, ...)`` on
    every image of the batch (each image gets its own random parameters).
    """

    enabled: tuple[str, ...] = MODEL_2
    max_per_batch: int = 2
    config: AugmentationConfig = field(default_factory=AugmentationConfig)

    def __post_init__(self) -> None:
        object.__setattr__(self, "enabled", tuple(self.enabled))
        _in_order(self.enabled)
        if self.max_per_batch < 0:
            raise AugmentationError(f"max_per_batch must be >= 0, got {self.max_per_batch}")

    def choose(self, rng: np.random.Generator) -> tuple[str, ...]:
        """A count uniform in ``0..max_per_batch``, then that many distinct enabled names
        (uniformly, without replacement), in registry order."""
        most = min(self.max_per_batch, len(self.enabled))
        count = int(rng.integers(0, most + 1))
        picked = rng.choice(len(self.enabled), size=count, replace=False)
        return _in_order(tuple(self.enabled[index] for index in picked))

    def apply(
        self,
        names: tuple[str, ...] | list[str],
        image: np.ndarray,
        boxes: np.ndarray,
        labels: np.ndarray,
        rng: np.random.Generator,
    ) -> Sample:
        """Apply the named augmentations to one sample in registry order (see
        :data:`AUGMENTATIONS`), drawing their parameters from ``rng`` and :attr:`config`."""
        sample = _checked(image, boxes, labels)
        for name in _in_order(tuple(names)):
            sample = AUGMENTATIONS[name](*sample, rng, self.config)
        return sample
