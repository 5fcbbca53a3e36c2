"""Procedural terrain textures, one per formation class (Fmn_A .. Fmn_H, Fmn_J).

Each formation gets its own colour family *and* its own pattern, so that a small CNN can tell
them apart from a patch of a few tens of pixels; every texture is drawn from a seeded
generator, so no two patches are identical. The nine are:

========  =====================================  ==========================================
class     colour family                          pattern
========  =====================================  ==========================================
Fmn_A     buff / tan (sandstone)                 thin horizontal bedding stripes, wavy
Fmn_B     pinkish grey (granite)                 dense black-and-white speckle
Fmn_C     brick red-brown                        blocky joints: offset blocks, dark joints
Fmn_D     near-black (coal, shale)               thin pale cracks
Fmn_E     ochre to rust (weathered overburden)   smooth gradient, faint grain
Fmn_F     olive / grey-green                     broad sharp-edged diagonal bands
Fmn_G     maroon / mauve                         large soft mottles of two shades
Fmn_H     grey-brown matrix                      gravel: many small pale pebbles
Fmn_J     pale blue-white (limestone)            vertical streaks
========  =====================================  ==========================================

A texture function takes ``(rng, height, width)`` and returns a ``(height, width, 3)`` float32
RGB image with values in [0, 255] (not yet clipped or quantised; the renderer does that).
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from dragline_perception.detection.classes import FORMATIONS, class_id

__all__ = ["TEXTURES", "formation_texture", "sky_texture", "smooth_noise"]

Texture = Callable[[np.random.Generator, int, int], np.ndarray]


def smooth_noise(rng: np.random.Generator, height: int, width: int, cell_px: float) -> np.ndarray:
    """Value noise: ``(height, width)`` float32 in [0, 1], features about ``cell_px`` wide."""
    rows = int(height / cell_px) + 2
    cols = int(width / cell_px) + 2
    coarse = rng.random((rows, cols), dtype=np.float32)
    fine = cv2.resize(coarse, (int(cols * cell_px), int(rows * cell_px)), cv2.INTER_LINEAR)
    dy = int(rng.integers(0, max(1, fine.shape[0] - height)))
    dx = int(rng.integers(0, max(1, fine.shape[1] - width)))
    return fine[dy : dy + height, dx : dx + width]


def _grain(rng: np.random.Generator, height: int, width: int, amplitude: float) -> np.ndarray:
    """Per-pixel grain, ``(height, width)`` float32 uniform in [-amplitude/2, amplitude/2)."""
    grain = rng.random((height, width), dtype=np.float32)
    grain -= 0.5
    grain *= amplitude
    return grain


def _colour(rgb: tuple[float, float, float], rng: np.random.Generator, jitter: float = 0.06):
    """An RGB colour ``(3,)`` float32 with a small random shift of shade and hue."""
    shift = (1.0 + rng.normal(0.0, jitter)) * (1.0 + rng.normal(0.0, jitter / 2, 3))
    return (np.asarray(rgb) * shift).astype(np.float32)


def _mix(
    low: np.ndarray, high: np.ndarray, t: np.ndarray, grain: np.ndarray | None = None
) -> list[np.ndarray]:
    """Blend two ``(3,)`` colours by ``t`` ``(H, W)``: three ``(H, W)`` float32 planes R, G, B.

    Working plane by plane (not on an ``(H, W, 3)`` array) keeps numpy's loops contiguous.
    """
    planes = []
    for channel in range(3):
        plane = t * float(high[channel] - low[channel])
        plane += float(low[channel])
        if grain is not None:
            plane += grain
        planes.append(plane)
    return planes


def _paint(planes: list[np.ndarray], where: np.ndarray, rgb: tuple[float, float, float]) -> None:
    """Set the pixels ``where`` ``(H, W)`` bool of the three planes to one colour, in place."""
    for plane, value in zip(planes, rgb, strict=True):
        plane[where] = value


def _bedded(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Fmn_A: tan sandstone with thin wavy horizontal bedding."""
    period = rng.uniform(4.0, 8.0)
    y = np.arange(height, dtype=np.float32)[:, None]
    warp = smooth_noise(rng, height, width, rng.uniform(20, 40)) * rng.uniform(3, 7)
    stripes = np.sin((y + warp) * (2 * np.pi / period)) * 0.5 + 0.5
    light, dark = _colour((214, 186, 138), rng), _colour((150, 118, 76), rng)
    return cv2.merge(_mix(dark, light, stripes * stripes, _grain(rng, height, width, 24)))


def _speckled(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Fmn_B: pinkish-grey granite with dense black and white speckle."""
    planes = _mix(
        _colour((150, 138, 140), rng),
        _colour((186, 170, 172), rng),
        smooth_noise(rng, height, width, 12.0),
    )
    draw = rng.random((height, width), dtype=np.float32)
    _paint(planes, draw < 0.14, (35, 32, 34))
    _paint(planes, draw > 0.88, (240, 236, 236))
    return cv2.merge(planes)


def _blocky(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Fmn_C: red-brown rock broken into offset blocks with dark joints."""
    block_w, block_h = rng.uniform(11, 20), rng.uniform(7, 13)
    y = np.arange(height, dtype=np.float32)[:, None] + rng.uniform(0, block_h)
    x = np.arange(width, dtype=np.float32)[None, :] + rng.uniform(0, block_w)
    row = (y // block_h).astype(np.int64)
    xs = x + (row % 2) * (block_w / 2)
    col = (xs // block_w).astype(np.int64)
    shades = rng.uniform(0.75, 1.15, (row.max() + 1, col.max() + 1)).astype(np.float32)
    planes = _mix(
        np.zeros(3, np.float32),
        _colour((156, 78, 52), rng),
        shades[row, col],
        _grain(rng, height, width, 18),
    )
    _paint(planes, ((y % block_h) < 1.0) | ((xs % block_w) < 1.0), (48, 26, 20))
    return cv2.merge(planes)


def _cracked(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Fmn_D: near-black coal or shale with thin pale cracks."""
    canvas = cv2.merge(
        _mix(
            _colour((38, 38, 44), rng),
            _colour((70, 70, 78), rng),
            smooth_noise(rng, height, width, 15.0),
            _grain(rng, height, width, 14),
        )
    )
    crack = tuple(float(c) for c in _colour((175, 175, 170), rng))
    for _ in range(max(4, int(height * width / 1500))):
        start = rng.uniform((0, 0), (width, height))
        walk = start + np.cumsum(rng.normal(0.0, 6.0, (int(rng.integers(4, 9)), 2)), axis=0)
        cv2.polylines(canvas, [walk.astype(np.int32)], False, crack, 1, cv2.LINE_8)
    return canvas


def _gradient(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Fmn_E: ochre-to-rust weathered overburden, a smooth gradient with faint grain."""
    angle = rng.uniform(0, 2 * np.pi)
    y = np.arange(height, dtype=np.float32)[:, None] * np.float32(np.sin(angle) / height)
    x = np.arange(width, dtype=np.float32)[None, :] * np.float32(np.cos(angle) / width)
    t = (x + y) * 0.5 + 0.5 + 0.25 * (smooth_noise(rng, height, width, 30.0) - 0.5)
    return cv2.merge(
        _mix(
            _colour((226, 160, 52), rng),
            _colour((150, 72, 26), rng),
            np.clip(t, 0.0, 1.0),
            _grain(rng, height, width, 10),
        )
    )


def _banded(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Fmn_F: olive and grey-green rock in broad, sharp-edged diagonal bands."""
    angle = rng.uniform(np.pi / 6, np.pi / 3) * rng.choice((-1.0, 1.0))
    scale = 2 * np.pi / rng.uniform(9.0, 17.0)
    y = np.arange(height, dtype=np.float32)[:, None] * np.float32(np.sin(angle) * scale)
    x = np.arange(width, dtype=np.float32)[None, :] * np.float32(np.cos(angle) * scale)
    phase = x + y + 1.5 * smooth_noise(rng, height, width, 25.0)
    bands = (np.sin(phase) > 0).astype(np.float32)
    return cv2.merge(
        _mix(
            _colour((96, 112, 68), rng),
            _colour((160, 170, 120), rng),
            bands,
            _grain(rng, height, width, 20),
        )
    )


def _mottled(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Fmn_G: maroon clay with large soft mauve mottles."""
    blotch = smooth_noise(rng, height, width, rng.uniform(7, 12))
    t = np.clip((blotch - 0.45) * 5.0, 0.0, 1.0)
    return cv2.merge(
        _mix(
            _colour((112, 60, 72), rng),
            _colour((188, 140, 150), rng),
            t,
            _grain(rng, height, width, 16),
        )
    )


def _gravel(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Fmn_H: grey-brown matrix packed with small pale pebbles."""
    canvas = cv2.merge(
        _mix(
            _colour((104, 92, 80), rng),
            _colour((128, 114, 98), rng),
            smooth_noise(rng, height, width, 10.0),
        )
    )
    pebble = _colour((200, 190, 172), rng)
    count = max(10, int(height * width / 60))
    centres = rng.uniform((0, 0), (width, height), (count, 2)).astype(np.int32).tolist()
    radii = rng.integers(1, 3, count).tolist()
    shades = rng.uniform(0.7, 1.1, count).tolist()
    for (cx, cy), radius, shade in zip(centres, radii, shades, strict=True):
        colour = (float(pebble[0] * shade), float(pebble[1] * shade), float(pebble[2] * shade))
        cv2.circle(canvas, (cx, cy), radius, colour, -1, cv2.LINE_8)
    return canvas


def _streaked(rng: np.random.Generator, height: int, width: int) -> np.ndarray:
    """Fmn_J: pale blue-white limestone with vertical streaks."""
    columns = rng.random((1, width // 2 + 2), dtype=np.float32)
    streaks = cv2.resize(columns, (columns.shape[1] * 2, height), cv2.INTER_LINEAR)[:, :width]
    t = np.clip(streaks * (0.6 + 0.6 * smooth_noise(rng, height, width, 22.0)), 0.0, 1.0)
    return cv2.merge(
        _mix(
            _colour((224, 228, 232), rng),
            _colour((150, 160, 172), rng),
            t * t,
            _grain(rng, height, width, 12),
        )
    )


#: formation class id -> texture function ``(rng, height, width) -> (H, W, 3) float32``.
TEXTURES: dict[int, Texture] = {
    class_id(name): function
    for name, function in zip(
        FORMATIONS,
        (_bedded, _speckled, _blocky, _cracked, _gradient, _banded, _mottled, _gravel, _streaked),
        strict=True,
    )
}


def formation_texture(class_index: int, seed: int, height: int, width: int) -> np.ndarray:
    """The texture of one formation region: ``(height, width, 3)`` float32 RGB in ~[0, 255].

    Deterministic for ``(class_index, seed, height, width)``. Raises ``KeyError`` for a class
    id that is not a formation.
    """
    try:
        texture = TEXTURES[class_index]
    except KeyError:
        raise KeyError(f"class id {class_index} is not a formation class") from None
    return texture(np.random.default_rng(seed), height, width)


def sky_texture(seed: int, height: int, width: int) -> np.ndarray:
    """A hazy sky: ``(height, width, 3)`` float32 RGB, blue at the top to pale at the bottom,
    with soft cloud mottling. Deterministic for ``(seed, height, width)``."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None] * np.ones((1, width), np.float32)
    t += 0.35 * smooth_noise(rng, height, width, 20.0)
    return cv2.merge(
        _mix(_colour((96, 140, 204), rng), _colour((214, 222, 232), rng), np.clip(t, 0.0, 1.0))
    )
