"""Procedural silhouettes of the eight equipment classes and site personnel.

Each class is a short drawing function over a :class:`Pen` in a canonical frame: ``u`` to the
right and ``y`` down, both in units of the object's height, ``y`` from 0 (top) to 1 (bottom)
and ``u`` across ``[-aspect/2, aspect/2]`` (:data:`ASPECT`). Machines face right (+u); the
pen's transform mirrors, tilts, scales and places them. The pen paints every primitive twice,
once in colour on the image and once with the object's value on an ``(H, W)`` uint8 id map, so
the pixels an object was drawn on, and hence its exact box, are known (objects drawn later
overwrite earlier ones: painter's order gives occlusion).

Shapes and colour schemes (before per-object jitter):

* Blast Drill: blue deck and cab on tracks, tall lattice mast with a drill pipe.
* Dozer: orange body and cab on a track, tall grey blade in front, ripper behind.
* Dragline: white house with a red stripe on a tub, A-frame, long lattice boom, ropes and a
  hanging bucket.
* Dragline Bucket (a close-up): rust-brown open trapezoid, arch, teeth, drag chains.
* Grader: long cream frame with a rear cab, one front and two rear wheels, mid blade.
* Haul Truck: yellow box bed with canopy and cab on two big black wheels.
* Human: small figure with a hard hat, hi-vis orange or lime vest with silver stripes.
* Loader: green-yellow articulated body on two wheels, arms and a front bucket.
* Shovel: red house on crawlers, gantry, short boom, dipper on its stick.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import cv2
import numpy as np

from dragline_perception.detection.classes import class_id

__all__ = ["ASPECT", "PALETTES", "SPRITES", "Pen", "draw_object", "object_palette"]

_SHIFT = 4  # cv2 fixed-point bits: vertices to 1/16 pixel
_ONE = 1 << _SHIFT
Point = tuple[float, float]
Colour = tuple[float, float, float]


class Pen:
    """Draws primitives given in an object's canonical frame onto an image and an id map.

    Args:
        image: ``(H, W, 3)`` uint8 RGB, drawn on in place.
        ids: ``(H, W)`` uint8 id map, drawn on in place with ``value``.
        value: the object's id value (1..255).
        centre_xy_px: image position of the frame point ``(u, y) = (0, 0.5)``, pixels.
        height_px: object height (one frame unit), pixels.
        mirror: flip left-right (the machine faces left).
        angle_deg: tilt, degrees, positive turns the object clockwise on screen.
    """

    def __init__(
        self,
        image: np.ndarray,
        ids: np.ndarray,
        value: int,
        centre_xy_px: tuple[float, float],
        height_px: float,
        mirror: bool,
        angle_deg: float,
    ) -> None:
        self.image, self.ids, self.value = image, ids, int(value)
        self.height_px = float(height_px)
        cos, sin = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
        flip = -1.0 if mirror else 1.0
        self._matrix = height_px * np.array([[flip * cos, -sin], [flip * sin, cos]]) * _ONE
        self._offset = np.asarray(centre_xy_px, dtype=np.float64) * _ONE

    def _fixed(self, points: Sequence[Point]) -> np.ndarray:
        """Frame points ``(K, 2)`` -> fixed-point pixel vertices ``(K, 2)`` int32."""
        frame = np.asarray(points, dtype=np.float64) - (0.0, 0.5)
        return np.rint(frame @ self._matrix.T + self._offset).astype(np.int32)

    def _px(self, length: float) -> int:
        """A frame length as a whole line thickness in pixels (at least 1)."""
        return max(1, round(length * self.height_px))

    def poly(self, points: Sequence[Point], colour: Colour) -> None:
        """A filled polygon."""
        vertices = [self._fixed(points)]
        cv2.fillPoly(self.image, vertices, colour, cv2.LINE_8, _SHIFT)
        cv2.fillPoly(self.ids, vertices, self.value, cv2.LINE_8, _SHIFT)

    def rect(self, u0: float, y0: float, u1: float, y1: float, colour: Colour) -> None:
        """A filled rectangle with corners ``(u0, y0)`` and ``(u1, y1)`` (tilts with the object)."""
        self.poly(((u0, y0), (u1, y0), (u1, y1), (u0, y1)), colour)

    def circle(self, u: float, y: float, radius: float, colour: Colour) -> None:
        """A filled disc."""
        centre = tuple(int(c) for c in self._fixed(((u, y),))[0])
        r = round(radius * self.height_px * _ONE)
        cv2.circle(self.image, centre, r, colour, -1, cv2.LINE_8, _SHIFT)
        cv2.circle(self.ids, centre, r, self.value, -1, cv2.LINE_8, _SHIFT)

    def line(self, points: Sequence[Point], width: float, colour: Colour) -> None:
        """An open polyline ``width`` frame units thick."""
        vertices = [self._fixed(points)]
        thickness = self._px(width)
        cv2.polylines(self.image, vertices, False, colour, thickness, cv2.LINE_8, _SHIFT)
        cv2.polylines(self.ids, vertices, False, self.value, thickness, cv2.LINE_8, _SHIFT)

    def lattice(self, start: Point, end: Point, depth: float, bays: int, colour: Colour) -> None:
        """A lattice girder (boom, mast): two chords ``depth`` apart with zig-zag lacing."""
        a, b = np.asarray(start), np.asarray(end)
        along = b - a
        normal = np.array([-along[1], along[0]]) / np.hypot(*along) * depth / 2
        t = np.linspace(0.0, 1.0, bays + 1)[:, None]
        upper, lower = a + normal + t * along, a - normal + t * along
        zigzag = np.where((np.arange(bays + 1) % 2 == 0)[:, None], upper, lower)
        width = depth * 0.14
        self.line(upper.tolist(), width, colour)
        self.line(lower.tolist(), width, colour)
        self.line(zigzag.tolist(), width * 0.7, colour)


Palette = dict[str, Colour]

#: class name -> named part colours (RGB, 0..255) before per-object jitter.
PALETTES: dict[str, Palette] = {
    "Blast Drill": {
        "body": (40, 86, 168),
        "mast": (70, 110, 190),
        "dark": (34, 34, 38),
        "glass": (40, 52, 62),
        "pipe": (170, 170, 172),
    },
    "Dozer": {
        "body": (238, 148, 22),
        "blade": (120, 112, 100),
        "dark": (40, 38, 36),
        "glass": (42, 56, 66),
        "wheel": (120, 120, 120),
    },
    "Dragline": {
        "body": (214, 210, 200),
        "stripe": (182, 40, 32),
        "boom": (196, 196, 186),
        "dark": (52, 50, 48),
        "glass": (40, 54, 66),
        "rope": (30, 30, 30),
    },
    "Dragline Bucket": {
        "body": (118, 84, 58),
        "inside": (44, 36, 30),
        "steel": (176, 174, 168),
        "chain": (66, 64, 62),
    },
    "Grader": {
        "body": (232, 206, 118),
        "dark": (30, 30, 30),
        "blade": (92, 92, 96),
        "glass": (44, 58, 70),
        "hub": (150, 150, 150),
    },
    "Haul Truck": {
        "body": (244, 196, 18),
        "shade": (190, 146, 14),
        "dark": (26, 26, 26),
        "chassis": (62, 62, 62),
        "glass": (42, 56, 70),
        "hub": (128, 128, 128),
    },
    "Human": {
        "vest": (255, 118, 16),
        "stripe": (222, 222, 222),
        "skin": (200, 156, 118),
        "hat": (250, 250, 246),
        "legs": (38, 48, 82),
        "boot": (24, 22, 20),
    },
    "Loader": {
        "body": (168, 186, 42),
        "dark": (28, 28, 28),
        "bucket": (82, 80, 78),
        "glass": (40, 54, 66),
        "hub": (140, 140, 140),
    },
    "Shovel": {
        "body": (196, 52, 34),
        "roof": (226, 222, 214),
        "boom": (150, 60, 40),
        "dark": (44, 42, 40),
        "glass": (40, 54, 66),
        "rope": (30, 30, 30),
    },
}


def _blast_drill(pen: Pen, c: Palette) -> None:
    pen.rect(-0.3, 0.88, 0.3, 1.0, c["dark"])
    pen.circle(-0.3, 0.94, 0.06, c["dark"])
    pen.circle(0.3, 0.94, 0.06, c["dark"])
    pen.rect(-0.34, 0.68, 0.22, 0.88, c["body"])
    pen.rect(-0.34, 0.5, -0.06, 0.68, c["body"])
    pen.rect(-0.3, 0.54, -0.1, 0.62, c["glass"])
    pen.line(((0.14, 0.04), (0.14, 0.98)), 0.025, c["pipe"])
    pen.lattice((0.14, 0.9), (0.14, 0.0), 0.12, 12, c["mast"])
    pen.rect(0.06, 0.0, 0.22, 0.04, c["mast"])


def _dozer(pen: Pen, c: Palette) -> None:
    pen.rect(-0.58, 0.72, 0.42, 1.0, c["dark"])
    pen.circle(-0.58, 0.86, 0.14, c["dark"])
    pen.circle(0.42, 0.86, 0.14, c["dark"])
    for u in (-0.4, -0.15, 0.1, 0.3):
        pen.circle(u, 0.88, 0.06, c["wheel"])
    pen.poly(((-0.56, 0.42), (0.1, 0.42), (0.42, 0.5), (0.42, 0.72), (-0.56, 0.72)), c["body"])
    pen.rect(-0.52, 0.06, -0.06, 0.42, c["body"])
    pen.rect(-0.46, 0.12, -0.12, 0.3, c["glass"])
    pen.line(((0.2, 0.62), (0.58, 0.78)), 0.05, c["body"])
    pen.poly(((0.52, 0.3), (0.7, 0.26), (0.76, 0.6), (0.7, 1.0), (0.54, 1.0)), c["blade"])
    pen.line(((-0.56, 0.6), (-0.72, 0.66), (-0.72, 0.92)), 0.05, c["blade"])


def _dragline(pen: Pen, c: Palette) -> None:
    pen.line(((-0.5, 0.25), (1.12, 0.03)), 0.01, c["rope"])
    pen.lattice((-0.18, 0.8), (1.12, 0.04), 0.07, 16, c["boom"])
    pen.line(((1.12, 0.04), (0.96, 0.74)), 0.01, c["rope"])
    pen.line(((0.96, 0.8), (-0.15, 0.84)), 0.01, c["rope"])
    pen.poly(((0.84, 0.74), (1.08, 0.74), (1.04, 0.88), (0.88, 0.88)), c["dark"])
    pen.rect(-1.0, 0.88, -0.2, 1.0, c["dark"])
    pen.rect(-1.08, 0.55, -0.12, 0.88, c["body"])
    pen.rect(-1.08, 0.68, -0.12, 0.72, c["stripe"])
    for u in (-0.98, -0.78, -0.58, -0.38):
        pen.rect(u, 0.59, u + 0.12, 0.65, c["glass"])
    pen.line(((-0.78, 0.56), (-0.5, 0.24), (-0.24, 0.56)), 0.03, c["boom"])


def _dragline_bucket(pen: Pen, c: Palette) -> None:
    pen.line(((-0.55, 0.36), (-0.1, 0.02), (0.45, 0.36)), 0.03, c["chain"])
    pen.poly(((-0.62, 0.32), (0.46, 0.32), (0.62, 0.94), (-0.46, 0.94)), c["body"])
    pen.poly(((-0.54, 0.36), (0.38, 0.36), (0.42, 0.5), (-0.5, 0.5)), c["inside"])
    pen.line(((0.3, 0.34), (0.36, 0.1), (0.56, 0.1), (0.6, 0.52)), 0.06, c["body"])
    for y in (0.6, 0.7, 0.8, 0.9):
        pen.poly(((0.52, y - 0.04), (0.7, y), (0.54, y + 0.04)), c["steel"])
    pen.line(((-0.46, 0.94), (0.6, 0.94)), 0.03, c["steel"])


def _grader(pen: Pen, c: Palette) -> None:
    for u in (-0.98, -0.62, 1.08):
        pen.circle(u, 0.82, 0.17, c["dark"])
        pen.circle(u, 0.82, 0.06, c["hub"])
    pen.rect(-1.2, 0.46, -0.36, 0.72, c["body"])
    pen.poly(
        ((-0.4, 0.46), (0.9, 0.4), (1.16, 0.56), (1.06, 0.64), (0.88, 0.5), (-0.4, 0.56)), c["body"]
    )
    pen.rect(-0.6, 0.08, -0.16, 0.46, c["body"])
    pen.rect(-0.54, 0.12, -0.22, 0.36, c["glass"])
    pen.line(((0.9, 0.5), (0.3, 0.72)), 0.03, c["dark"])
    pen.poly(((-0.06, 0.72), (0.56, 0.66), (0.6, 0.8), (-0.02, 0.86)), c["blade"])


def _haul_truck(pen: Pen, c: Palette) -> None:
    pen.rect(-0.8, 0.5, 0.8, 0.62, c["chassis"])
    for u in (-0.5, 0.5):
        pen.circle(u, 0.76, 0.24, c["dark"])
        pen.circle(u, 0.76, 0.09, c["hub"])
    pen.rect(0.44, 0.22, 0.8, 0.5, c["body"])
    pen.rect(0.54, 0.26, 0.76, 0.38, c["glass"])
    pen.poly(((-0.85, 0.14), (0.38, 0.14), (0.38, 0.52), (-0.62, 0.52)), c["body"])
    pen.poly(((0.3, 0.05), (0.84, 0.05), (0.84, 0.12), (0.38, 0.16)), c["body"])
    for u in (-0.45, -0.1, 0.22):
        pen.line(((u, 0.16), (u, 0.5)), 0.025, c["shade"])


def _human(pen: Pen, c: Palette) -> None:
    pen.rect(-0.1, 0.5, -0.015, 0.93, c["legs"])
    pen.rect(0.015, 0.5, 0.1, 0.93, c["legs"])
    pen.rect(-0.12, 0.93, 0.0, 1.0, c["boot"])
    pen.rect(0.01, 0.93, 0.13, 1.0, c["boot"])
    pen.line(((-0.1, 0.2), (-0.17, 0.48)), 0.05, c["vest"])
    pen.line(((0.1, 0.2), (0.17, 0.48)), 0.05, c["vest"])
    pen.rect(-0.11, 0.17, 0.11, 0.52, c["vest"])
    pen.rect(-0.11, 0.3, 0.11, 0.33, c["stripe"])
    pen.rect(-0.11, 0.41, 0.11, 0.44, c["stripe"])
    pen.circle(0.0, 0.1, 0.065, c["skin"])
    pen.poly(((-0.075, 0.08), (-0.06, 0.03), (0.0, 0.015), (0.06, 0.03), (0.075, 0.08)), c["hat"])
    pen.line(((-0.095, 0.08), (0.095, 0.08)), 0.015, c["hat"])


def _loader(pen: Pen, c: Palette) -> None:
    for u in (-0.45, 0.4):
        pen.circle(u, 0.76, 0.24, c["dark"])
        pen.circle(u, 0.76, 0.09, c["hub"])
    pen.rect(-0.95, 0.44, -0.78, 0.7, c["body"])
    pen.poly(((-0.85, 0.36), (-0.1, 0.36), (-0.1, 0.68), (-0.85, 0.68)), c["body"])
    pen.rect(-0.22, 0.08, 0.18, 0.46, c["body"])
    pen.rect(-0.16, 0.12, 0.12, 0.3, c["glass"])
    pen.rect(0.1, 0.46, 0.46, 0.64, c["body"])
    pen.line(((0.0, 0.44), (0.74, 0.56)), 0.07, c["body"])
    pen.poly(((0.64, 0.42), (0.92, 0.46), (0.95, 0.96), (0.66, 0.98), (0.6, 0.8)), c["bucket"])
    pen.line(((0.66, 0.98), (0.95, 0.96)), 0.025, c["dark"])


def _shovel(pen: Pen, c: Palette) -> None:
    pen.rect(-0.72, 0.84, 0.32, 1.0, c["dark"])
    pen.circle(-0.72, 0.92, 0.08, c["dark"])
    pen.circle(0.32, 0.92, 0.08, c["dark"])
    pen.rect(-0.5, 0.74, 0.14, 0.84, c["dark"])
    pen.line(((0.14, 0.64), (0.7, 0.08)), 0.07, c["boom"])
    pen.circle(0.7, 0.08, 0.05, c["dark"])
    pen.line(((0.7, 0.08), (0.76, 0.46)), 0.012, c["rope"])
    pen.line(((0.22, 0.5), (0.66, 0.62)), 0.05, c["boom"])
    pen.poly(((0.6, 0.44), (0.86, 0.46), (0.84, 0.8), (0.64, 0.8)), c["dark"])
    pen.rect(-0.8, 0.42, 0.2, 0.74, c["body"])
    pen.rect(-0.8, 0.4, 0.2, 0.46, c["roof"])
    pen.rect(-0.1, 0.5, 0.14, 0.6, c["glass"])
    pen.line(((-0.62, 0.41), (-0.36, 0.12), (-0.1, 0.41)), 0.035, c["boom"])


DrawFn = Callable[[Pen, Palette], None]

#: class id -> drawing function ``(pen, palette) -> None``.
SPRITES: dict[int, DrawFn] = {
    class_id(name): fn
    for name, fn in (
        ("Blast Drill", _blast_drill),
        ("Dozer", _dozer),
        ("Dragline", _dragline),
        ("Dragline Bucket", _dragline_bucket),
        ("Grader", _grader),
        ("Haul Truck", _haul_truck),
        ("Human", _human),
        ("Loader", _loader),
        ("Shovel", _shovel),
    )
}

#: class id -> canonical width / height of the silhouette (the frame's ``u`` extent).
ASPECT: dict[int, float] = {
    class_id(name): aspect
    for name, aspect in (
        ("Blast Drill", 0.7),
        ("Dozer", 1.6),
        ("Dragline", 2.4),
        ("Dragline Bucket", 1.35),
        ("Grader", 2.45),
        ("Haul Truck", 1.7),
        ("Human", 0.35),
        ("Loader", 1.95),
        ("Shovel", 1.7),
    )
}

_NAME_BY_ID = {class_id(name): name for name in PALETTES}


def object_palette(class_index: int, colour_seed: int, jitter: float) -> Palette:
    """The part colours of one object: its class palette with a seeded shade and hue shift.

    ``jitter`` is the relative standard deviation of the shift (0 gives the class palette).
    A person's vest is orange or lime, chosen by the seed.
    """
    rng = np.random.default_rng(colour_seed)
    gain = (1.0 + rng.normal(0.0, jitter)) * (1.0 + rng.normal(0.0, jitter / 2, 3))
    palette = dict(PALETTES[_NAME_BY_ID[class_index]])
    if "vest" in palette and rng.random() < 0.5:
        palette["vest"] = (206, 240, 40)
    return {
        part: tuple(float(v) for v in np.clip(np.asarray(rgb) * gain, 0, 255))
        for part, rgb in palette.items()
    }


def draw_object(
    pen: Pen, class_index: int, colour_seed: int = 0, colour_jitter: float = 0.0
) -> None:
    """Draw one equipment or person silhouette with ``pen``; ``KeyError`` for a formation id."""
    try:
        draw = SPRITES[class_index]
    except KeyError:
        raise KeyError(f"class id {class_index} has no silhouette (it is a formation)") from None
    draw(pen, object_palette(class_index, colour_seed, colour_jitter))
