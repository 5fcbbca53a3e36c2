"""Procedural, exactly labelled surface-mine scenes for training and testing DragNet.

No real mine images are available, so the detector (thesis 4.2-4.3: 18 classes, boxes
annotated in LabelImg's Pascal VOC format) is trained and tested on drawn scenes: 1-3
textured formation regions (:mod:`.synthetic_textures`), an optional sky, 1-4 pieces of
equipment or people (:mod:`.synthetic_sprites`) at random scale, place, mirror, tilt and
colour, then lighting, blur and sensor noise. A scene is a :class:`SceneLayout` (plain data,
:mod:`.synthetic_layout`) drawn by :func:`render_layout`; :func:`generate_scene` does both
from one seed.

Images are RGB uint8 ``(H, W, 3)``. Boxes follow :class:`ImageAnnotation`: pixels, continuous
``[xmin, xmax) x [ymin, ymax)``. Each box is the tight extent of the pixels that show the item
in the final image (its visible mask, after occlusion by items drawn later and clipping to the
image), taken from the id map the renderer paints along with the colours; blur, applied last,
may spread colour a pixel or two beyond it.

Labelling policy: an object whose visible pixels are fewer than ``min_visible_fraction``
(0.4) of the in-image pixels it was drawn on (occlusion counts, truncation by the border does
not), and a formation region covering less than ``min_formation_fraction`` (4 %) of the
image, are kept and marked *difficult* (VOC's flag; evaluation ignores them); only items with
no visible pixel at all are dropped, so nothing visible is ever left unlabelled.

Speed: about 4 ms per 300x300 scene (4.0-4.1 ms in three runs): the mean over 500
:func:`generate_scene` calls (seeds 0..499, after 20 warm-up calls), timed with
``time.perf_counter`` in one process pinned to one core (``taskset -c 0``,
``cv2.setNumThreads(1)``) of the development machine, a shared 2-core x86-64 VM, with numpy 2.4
and OpenCV 5.1. About a third of it is terrain texture, drawn at half resolution over each
region's bounding rectangle and upsampled; the rest is drawing the objects, labelling, lighting
and noise.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from dragline_perception.data.annotations import ImageAnnotation
from dragline_perception.data.synthetic_layout import (
    Blur,
    Lighting,
    PlacedObject,
    Polygon,
    SceneConfig,
    SceneLayout,
    TerrainRegion,
    sample_layout,
)
from dragline_perception.data.synthetic_sprites import Pen, draw_object
from dragline_perception.data.synthetic_textures import formation_texture, sky_texture
from dragline_perception.data.voc import write_voc
from dragline_perception.detection.classes import CLASS_NAMES

__all__ = [
    "Blur",
    "Lighting",
    "PlacedObject",
    "RenderedScene",
    "SceneConfig",
    "SceneLayout",
    "TerrainRegion",
    "dataset_scene",
    "generate_scene",
    "main",
    "render_layout",
    "render_scene",
    "sample_layout",
    "save_scene_grid",
    "scene_grid",
    "write_dataset",
]


@dataclass(frozen=True)
class RenderedScene:
    """A drawn scene with what it was drawn from.

    Attributes:
        image: ``(H, W, 3)`` uint8 RGB.
        annotation: the labelled boxes (formations first, then objects back to front).
        ids: ``(H, W)`` uint8 item map before blur: 0 for sky, ``i + 1`` where item ``i`` shows
            (items are the terrain regions, then the objects, in layout order).
        item_classes: ``(n_items,)`` class id of each item.
        visible_fraction: ``(n_items,)`` visible pixels over drawn pixels of each item.
        annotated_items: ``(N,)`` item index of each annotation row.
    """

    image: np.ndarray
    annotation: ImageAnnotation
    ids: np.ndarray
    item_classes: np.ndarray
    visible_fraction: np.ndarray
    annotated_items: np.ndarray


def _to_uint8(image: np.ndarray) -> np.ndarray:
    return np.clip(image, 0, 255, out=image).astype(np.uint8)


def _paint_background(layout: SceneLayout, width: int, height: int, ids: np.ndarray) -> np.ndarray:
    """Terrain and sky: a new ``(H, W, 3)`` uint8 image; their id values go into ``ids``.

    Each texture is drawn at half resolution over its polygon's bounding rectangle only, then
    upsampled (bilinear) and copied through the polygon's mask.
    """
    image = np.zeros((height, width, 3), np.uint8)
    layers: list[tuple[Polygon | None, Callable[[int, int], np.ndarray], int]] = [
        (r.polygon, partial(formation_texture, r.class_id, r.texture_seed), i + 1)
        for i, r in enumerate(layout.terrain)
    ]
    if layout.sky is not None:
        layers.append((layout.sky, partial(sky_texture, layout.noise_seed), 0))
    for polygon, texture, value in layers:
        x0, y0, x1, y1, mask = 0, 0, width, height, None
        if polygon is not None:
            vertices = np.rint(np.asarray(polygon) * 16).astype(np.int32)
            x0, y0 = np.clip(vertices.min(axis=0) // 16, 0, (width, height))
            x1, y1 = np.clip(vertices.max(axis=0) // 16 + 2, 0, (width, height))
            if x1 <= x0 or y1 <= y0:
                continue
            mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
            cv2.fillPoly(mask, [vertices - 16 * np.array([x0, y0])], 1, cv2.LINE_8, 4)
        w, h = int(x1 - x0), int(y1 - y0)
        patch = _to_uint8(texture((h + 1) // 2, (w + 1) // 2))
        patch = cv2.resize(patch, (w, h), interpolation=cv2.INTER_LINEAR)
        if mask is None:
            image[y0:y1, x0:x1] = patch
            ids[y0:y1, x0:x1] = value
        else:
            cv2.copyTo(patch, mask, image[y0:y1, x0:x1])  # writes into the view
            ids[y0:y1, x0:x1][mask.view(bool)] = value
    return image


def _apply_lighting(image: np.ndarray, lighting: Lighting) -> np.ndarray:
    levels = np.arange(256, dtype=np.float64)
    channel = np.array([1 + lighting.temperature, 1.0, 1 - lighting.temperature])
    lut = ((levels[:, None] - 128) * lighting.contrast + 128) * lighting.gain * channel
    image = cv2.LUT(image, np.clip(lut, 0, 255).astype(np.uint8)[None])
    if lighting.gradient:
        height, width = image.shape[:2]
        angle = np.radians(lighting.gradient_angle_deg)
        reach = lighting.gradient / (0.5 * np.hypot(width, height))
        gx = (np.arange(width) - width / 2) * np.cos(angle) * reach
        gy = (np.arange(height) - height / 2) * np.sin(angle) * reach
        gain = np.clip(128 * (1 + gy[:, None] + gx[None, :]), 0, 255).astype(np.uint8)
        image = cv2.multiply(image, cv2.cvtColor(gain, cv2.COLOR_GRAY2RGB), scale=1 / 128)
    return image


def _apply_blur(image: np.ndarray, blur: Blur) -> np.ndarray:
    if blur.kind == "gaussian" and blur.size_px > 0:
        return cv2.GaussianBlur(image, (0, 0), blur.size_px)
    if blur.kind == "motion" and blur.size_px >= 2:
        size = int(np.ceil(blur.size_px)) | 1
        kernel = np.zeros((size, size), np.float32)
        c, reach, angle = size // 2, (blur.size_px - 1) / 2, np.radians(blur.angle_deg)
        dx, dy = reach * np.cos(angle), reach * np.sin(angle)
        start, end = (round(c - dx), round(c - dy)), (round(c + dx), round(c + dy))
        cv2.line(kernel, start, end, 1.0, 1, cv2.LINE_AA)
        return cv2.filter2D(image, -1, kernel / kernel.sum())
    if blur.kind not in ("none", "gaussian", "motion"):
        raise ValueError(f"unknown blur kind {blur.kind!r}; use 'none', 'gaussian' or 'motion'")
    return image


def _apply_noise(image: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    if sigma <= 0:
        return image
    amplitude = max(1, round(sigma * np.sqrt(3)))  # uniform on [-a, a]: std ~ a / sqrt(3)
    # Random bytes mapped onto 0..2a by a table (fast; the bias of 256 mod (2a+1) is < 3 %).
    table = (np.arange(256) * (2 * amplitude + 1) // 256).astype(np.uint8)
    raw = np.frombuffer(np.random.default_rng(seed).bytes(image.size), np.uint8)
    noise = cv2.LUT(raw.reshape(image.shape), table)
    return cv2.addWeighted(image, 1.0, noise, 1.0, -float(amplitude))  # saturates to uint8


def render_scene(
    layout: SceneLayout,
    width: int,
    height: int,
    *,
    filename: str = "scene.png",
    min_visible_fraction: float = 0.4,
    min_formation_fraction: float = 0.04,
) -> RenderedScene:
    """Draw ``layout`` into a ``width`` x ``height`` image and label it; deterministic.

    The labelling policy (module docstring) uses ``min_visible_fraction`` and
    ``min_formation_fraction``; ``filename`` goes into the annotation.
    """
    n_terrain = len(layout.terrain)
    if n_terrain + len(layout.objects) > 255:
        raise ValueError("a layout holds at most 255 terrain regions and objects together")
    ids = np.zeros((height, width), np.uint8)
    image = _paint_background(layout, width, height, ids)
    drawn = np.zeros(n_terrain + len(layout.objects), np.int64)
    drawn[:n_terrain] = width * height
    for k, obj in enumerate(layout.objects):
        value = n_terrain + k + 1
        pen = Pen(image, ids, value, obj.centre_xy_px, obj.height_px, obj.mirror, obj.angle_deg)
        draw_object(pen, obj.class_id, obj.colour_seed, obj.colour_jitter)
        drawn[value - 1] = np.count_nonzero(ids == value)
    visible = np.bincount(ids.ravel(), minlength=256)[1 : len(drawn) + 1]
    fraction = visible / np.maximum(drawn, 1)
    item_classes = np.array(
        [r.class_id for r in layout.terrain] + [o.class_id for o in layout.objects], dtype=np.int64
    )
    items = np.flatnonzero(visible > 0)
    boxes = []
    for item in items:
        x, y, w, h = cv2.boundingRect((ids == item + 1).view(np.uint8))
        boxes.append((x, y, x + w, y + h))
    limits = np.where(
        np.arange(len(drawn)) < n_terrain, min_formation_fraction, min_visible_fraction
    )
    annotation = ImageAnnotation(
        filename,
        width,
        height,
        np.asarray(boxes, np.float64).reshape(-1, 4),
        item_classes[items],
        difficult=fraction[items] < limits[items],
    )
    image = _apply_lighting(image, layout.lighting)
    image = _apply_blur(image, layout.blur)
    image = _apply_noise(image, layout.noise_sigma, layout.noise_seed)
    return RenderedScene(image, annotation, ids, item_classes, fraction, items)


def render_layout(
    layout: SceneLayout, width: int, height: int, *, filename: str = "scene.png"
) -> tuple[np.ndarray, ImageAnnotation]:
    """Draw ``layout``: ``(image (H, W, 3) uint8 RGB, its ImageAnnotation)``; deterministic."""
    scene = render_scene(layout, width, height, filename=filename)
    return scene.image, scene.annotation


def _scene(
    rng: np.random.Generator, width: int, height: int, config: SceneConfig, filename: str
) -> tuple[np.ndarray, ImageAnnotation]:
    layout = sample_layout(rng, width, height, config)
    scene = render_scene(
        layout,
        width,
        height,
        filename=filename,
        min_visible_fraction=config.min_visible_fraction,
        min_formation_fraction=config.min_formation_fraction,
    )
    return scene.image, scene.annotation


def generate_scene(
    seed: int, width: int = 300, height: int = 300, config: SceneConfig | None = None
) -> tuple[np.ndarray, ImageAnnotation]:
    """A random labelled scene, the same for the same arguments: ``(image, annotation)``.

    ``image`` is ``(height, width, 3)`` uint8 RGB; the annotation's filename is
    ``scene_<seed>.png``.
    """
    config = SceneConfig() if config is None else config
    return _scene(np.random.default_rng(seed), width, height, config, f"scene_{seed}.png")


def dataset_scene(
    seed: int,
    index: int,
    width: int = 300,
    height: int = 300,
    config: SceneConfig | None = None,
    image_format: str = "png",
) -> tuple[np.ndarray, ImageAnnotation]:
    """Scene ``index`` of the dataset of ``seed``, as :func:`write_dataset` writes it (its
    annotation's filename is ``<index:06d>.<image_format>``); random access for a loader.

    It is drawn from ``np.random.default_rng([seed, index])``, so datasets of different seeds
    share no scene.
    """
    config = SceneConfig() if config is None else config
    rng = np.random.default_rng([seed, index])
    return _scene(rng, width, height, config, f"{index:06d}.{image_format}")


def write_dataset(
    out_dir: str | Path,
    count: int,
    seed: int = 0,
    width: int = 300,
    height: int = 300,
    config: SceneConfig | None = None,
    image_format: str = "png",
    *,
    progress: bool = True,
) -> list[ImageAnnotation]:
    """Write ``count`` scenes as ``out_dir/images/<id>.<format>`` plus a LabelImg Pascal VOC
    file ``out_dir/annotations/<id>.xml`` each; ``<id>`` is the 6-digit scene index.

    Scene ``i`` is :func:`dataset_scene` ``(seed, i, ...)``. ``image_format`` is ``"png"``
    or ``"jpg"`` (quality 95). Returns the annotations in index order.
    """
    if image_format not in ("png", "jpg"):
        raise ValueError(f"image_format must be 'png' or 'jpg', got {image_format!r}")
    config = SceneConfig() if config is None else config
    out = Path(out_dir)
    (out / "images").mkdir(parents=True, exist_ok=True)
    (out / "annotations").mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, 95] if image_format == "jpg" else []
    written = []
    for index in tqdm(range(count), desc="synth", unit="scene", disable=not progress):
        image, annotation = dataset_scene(seed, index, width, height, config, image_format)
        image_path = out / "images" / annotation.filename
        if not cv2.imwrite(str(image_path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR), params):
            raise OSError(f"could not write {image_path}")
        write_voc(
            annotation,
            out / "annotations" / f"{index:06d}.xml",
            folder="images",
            image_path=image_path.resolve(),
        )
        written.append(annotation)
    return written


def _class_colour(label: int) -> tuple[int, int, int]:
    hue = (label * 37) % 180
    rgb = cv2.cvtColor(np.array([[[hue, 230, 255]]], np.uint8), cv2.COLOR_HSV2RGB)[0, 0]
    return int(rgb[0]), int(rgb[1]), int(rgb[2])


def scene_grid(
    scenes: Sequence[tuple[np.ndarray, ImageAnnotation]], columns: int = 3
) -> np.ndarray:
    """Tile scenes (equal sizes) into one RGB uint8 image with their boxes and class names
    drawn; difficult boxes are dashed-looking thin lines."""
    tiles = []
    for image, annotation in scenes:
        tile = image.copy()
        for box, label, hard in zip(
            annotation.boxes, annotation.labels, annotation.difficult, strict=True
        ):
            x0, y0, x1, y1 = (int(v) for v in box)
            colour = _class_colour(int(label))
            cv2.rectangle(tile, (x0, y0), (x1 - 1, y1 - 1), colour, 1 if hard else 2)
            text = CLASS_NAMES[label] + (" (d)" if hard else "")
            (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.35, 1)
            cv2.rectangle(tile, (x0, y0), (x0 + w + 3, y0 + h + 4), (0, 0, 0), -1)
            cv2.putText(
                tile,
                text,
                (x0 + 2, y0 + h + 2),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.35,
                colour,
                1,
                cv2.LINE_AA,
            )
        tiles.append(tile)
    blank = np.zeros_like(tiles[0])
    tiles += [blank] * (-len(tiles) % columns)
    rows = [np.concatenate(tiles[i : i + columns], axis=1) for i in range(0, len(tiles), columns)]
    return np.concatenate(rows, axis=0)


def save_scene_grid(
    path: str | Path, scenes: Sequence[tuple[np.ndarray, ImageAnnotation]], columns: int = 3
) -> Path:
    """Save :func:`scene_grid` as a 256-colour PNG (Pillow's median-cut palette, about a
    quarter of the size of a true-colour PNG of these noisy images); returns the path."""
    from PIL import Image  # Pillow comes with matplotlib; imported only for this preview

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    grid = Image.fromarray(scene_grid(scenes, columns))
    grid.quantize(256, method=Image.Quantize.MEDIANCUT).save(path, "PNG", optimize=True)
    return path


def _parse_size(text: str) -> tuple[int, int]:
    try:
        width, _, height = text.lower().partition("x")
        size = (int(width), int(height or width))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be N or WxH, got {text!r}") from None
    if min(size) < 32:
        raise argparse.ArgumentTypeError(f"image size must be at least 32 pixels, got {text!r}")
    return size


def main(argv: Sequence[str] | None = None) -> int:
    """``dragline synth``: write a folder of synthetic labelled scenes; returns the exit code."""
    parser = argparse.ArgumentParser(
        prog="dragline synth",
        description="Write procedural mine scenes as images/ plus LabelImg Pascal VOC "
        "annotations/ (18 DragNet classes, exact boxes).",
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument("--count", type=int, default=100, help="number of scenes (100)")
    parser.add_argument("--seed", type=int, default=0, help="dataset seed (0)")
    parser.add_argument(
        "--size", type=_parse_size, default=(300, 300), help="image size, N or WxH pixels (300)"
    )
    parser.add_argument(
        "--format", choices=("png", "jpg"), default="png", help="image file format (png)"
    )
    parser.add_argument(
        "--grid",
        type=Path,
        default=None,
        help="also save a 2x3 preview of the first six scenes with boxes",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.count < 0:
        parser.error(f"--count must be >= 0, got {args.count}")
    width, height = args.size
    write_dataset(
        args.out, args.count, args.seed, width, height, None, args.format, progress=not args.quiet
    )
    if args.grid is not None:
        scenes = [dataset_scene(args.seed, i, width, height) for i in range(6)]
        save_scene_grid(args.grid, scenes)
    print(f"wrote {args.count} scenes to {args.out}")
    return 0
