"""Augmentations: hand-computed boxes, boxes that agree with the moved pixels, the policy."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np
import pytest

from dragline_perception.data.annotations import ImageAnnotation
from dragline_perception.data.augment import (
    AUGMENTATIONS,
    MODEL_2,
    AugmentationConfig,
    AugmentationError,
    AugmentationPolicy,
    Sample,
    clip_and_drop,
    crop,
    hflip,
    lighting,
    random_crop,
    rotate,
    salt_and_pepper,
    scale,
    translate,
    vflip,
)

COLOUR = (200, 50, 100)
NO_BOXES = (np.zeros((0, 4)), np.zeros(0, dtype=np.int64))


def blank(height: int = 80, width: int = 100) -> np.ndarray:
    return np.zeros((height, width, 3), dtype=np.uint8)


def one_box(*box: float, label: int = 3) -> tuple[np.ndarray, np.ndarray]:
    return np.array([box], dtype=np.float64), np.array([label], dtype=np.int64)


def painted(box: tuple[int, int, int, int], height: int, width: int) -> np.ndarray:
    """A black image with the integer box ``[xmin, ymin, xmax, ymax)`` filled in COLOUR."""
    image = blank(height, width)
    xmin, ymin, xmax, ymax = box
    image[ymin:ymax, xmin:xmax] = COLOUR
    return image


def mask_box(image: np.ndarray, half_covered: bool = False) -> np.ndarray:
    """The continuous box enclosing the non-black pixels (or those at least half COLOUR).

    Bilinear resampling turns an edge into a ramp that is 1/2 exactly where the edge went, so
    the half-covered pixels are the ones whose centres fell inside: their box is the true one
    to within 0.5 px (plus OpenCV's 1/32 px interpolation step).
    """
    covered = image[..., 0] >= COLOUR[0] / 2 if half_covered else image.any(axis=2)
    rows, cols = np.nonzero(covered)
    return np.array([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1], dtype=np.float64)


# --- hand-computed boxes ---------------------------------------------------------------------


def test_hflip_and_vflip_hand_computed() -> None:
    boxes, labels = one_box(10, 20, 30, 40)
    _, flipped, out_labels = hflip(blank(80, 100), boxes, labels)
    np.testing.assert_array_equal(flipped, [[70, 20, 90, 40]])
    np.testing.assert_array_equal(out_labels, labels)
    _, flipped, _ = vflip(blank(80, 100), boxes, labels)
    np.testing.assert_array_equal(flipped, [[10, 40, 30, 60]])


def test_translate_hand_computed() -> None:
    _, moved, _ = translate(blank(), *one_box(10, 20, 30, 40), dx=5, dy=-3)
    np.testing.assert_allclose(moved, [[15, 17, 35, 37]])


def test_rotate_90_hand_computed() -> None:
    # About (50, 50), counter-clockwise as displayed: x' = y, y' = 100 - x.
    image = painted((10, 20, 30, 40), 100, 100)
    out, turned, _ = rotate(image, *one_box(10, 20, 30, 40), angle_deg=90)
    np.testing.assert_allclose(turned, [[20, 70, 40, 90]], atol=1e-9)
    np.testing.assert_array_equal(out, np.rot90(image))


def test_scale_by_two_then_centre_crop_hand_computed() -> None:
    # Zoom x2 about (50, 50) keeping 100 x 100: x' = 2x - 50.
    boxes = np.array([[40, 45, 60, 55], [10, 40, 30, 60], [5, 5, 20, 20]], dtype=np.float64)
    out, scaled, labels = scale(blank(100, 100), boxes, np.array([1, 2, 3]), factor=2.0)
    assert out.shape == (100, 100, 3)
    # The second box becomes [-30, 30, 10, 70]: a quarter of it is left, just kept.
    np.testing.assert_allclose(scaled, [[30, 40, 70, 60], [0, 30, 10, 70]])
    np.testing.assert_array_equal(labels, [1, 2])


def test_scale_down_pads_to_original_size() -> None:
    out, scaled, _ = scale(
        painted((0, 0, 100, 100), 100, 100), *one_box(0, 0, 100, 100), factor=0.5
    )
    np.testing.assert_allclose(scaled, [[25, 25, 75, 75]])
    assert out.shape == (100, 100, 3)
    assert not out[:24].any() and not out[:, :24].any()


def test_clip_and_drop_rule() -> None:
    boxes = np.array(
        [
            [-10, 0, 10, 10],  # half inside: kept, clipped
            [-40, 0, 10, 10],  # a fifth inside: dropped
            [-30, 0, 10, 10],  # exactly a quarter inside: kept
            [99.5, 0, 120, 10],  # 0.5 px wide after clipping: dropped
            [20, 20, 30, 30],  # inside: unchanged
        ]
    )
    kept, labels = clip_and_drop(boxes, np.arange(5), width=100, height=50)
    np.testing.assert_allclose(kept, [[0, 0, 10, 10], [0, 0, 10, 10], [20, 20, 30, 30]])
    np.testing.assert_array_equal(labels, [0, 2, 4])
    kept, labels = clip_and_drop(boxes, np.arange(5), 100, 50, min_area_fraction=0.0, min_size=0.4)
    np.testing.assert_array_equal(labels, [0, 1, 2, 3, 4])


def test_translate_off_the_image_drops_the_box() -> None:
    boxes = np.array([[10, 10, 20, 20], [82, 10, 100, 20]], dtype=np.float64)
    _, moved, labels = translate(blank(), boxes, np.array([4, 5]), dx=15, dy=0)
    np.testing.assert_allclose(moved, [[25, 10, 35, 20]])  # the other keeps 3/18 < 0.25
    np.testing.assert_array_equal(labels, [4])


def test_crop_keeps_boxes_by_centre_rule() -> None:
    boxes = np.array(
        [
            [30, 30, 40, 40],  # centre (35, 35) inside: shifted
            [60, 60, 90, 90],  # overlaps, centre (75, 75) outside: dropped
            [10, 10, 40, 40],  # centre (25, 25) inside: clipped to the window
            [65, 45, 75, 55],  # centre on the right edge x = 70: outside (half-open)
        ],
        dtype=np.float64,
    )
    out, kept, labels = crop(
        blank(100, 100), boxes, np.arange(4), x0=20, y0=20, width=50, height=50
    )
    assert out.shape == (50, 50, 3)
    np.testing.assert_allclose(kept, [[10, 10, 20, 20], [0, 0, 20, 20]])
    np.testing.assert_array_equal(labels, [0, 2])


def test_random_crop_returns_input_when_no_box_can_survive() -> None:
    image = np.random.default_rng(0).integers(0, 256, (60, 90, 3), dtype=np.uint8)
    boxes, labels = one_box(10, 10, 10.5, 10.5)  # any crop keeping it leaves < 1 px
    out, kept, out_labels = random_crop(image, boxes, labels, np.random.default_rng(1))
    np.testing.assert_array_equal(out, image)
    np.testing.assert_array_equal(kept, boxes)
    np.testing.assert_array_equal(out_labels, labels)


def test_random_crop_sizes_and_boxes_inside() -> None:
    rng = np.random.default_rng(2)
    boxes = np.array([[5, 5, 40, 30], [50, 20, 95, 70], [20, 40, 60, 78]], dtype=np.float64)
    for _ in range(50):
        out, kept, labels = random_crop(blank(), boxes, np.arange(3), rng, area_range=(0.3, 0.6))
        height, width = out.shape[:2]
        assert 0.25 <= height * width / (80 * 100) <= 0.65
        assert len(kept) >= 1 and len(kept) == len(labels)
        ImageAnnotation("crop", width, height, kept, labels)  # validates every box


# --- pixels and boxes agree ------------------------------------------------------------------

Transform = Callable[[np.ndarray, np.ndarray, np.ndarray], Sample]
BOX = (23, 31, 57, 64)

EXACT: dict[str, Transform] = {
    "hflip": lambda i, b, lab: hflip(i, b, lab),
    "vflip": lambda i, b, lab: vflip(i, b, lab),
    "translate": lambda i, b, lab: translate(i, b, lab, dx=5, dy=-3),
    "translate_fraction": lambda i, b, lab: translate(i, b, lab, dx=-7.4, dy=2.6),
    "scale_up": lambda i, b, lab: scale(i, b, lab, factor=2.0),
    "scale_down": lambda i, b, lab: scale(i, b, lab, factor=0.6),
    "scale_aniso": lambda i, b, lab: scale(i, b, lab, factor=1.3, factor_y=0.9),
    "rotate_180": lambda i, b, lab: rotate(i, b, lab, angle_deg=180),
    "crop": lambda i, b, lab: crop(i, b, lab, x0=30, y0=10, width=50, height=60),
    "random_crop": lambda i, b, lab: random_crop(i, b, lab, np.random.default_rng(3)),
}


@pytest.mark.parametrize("name", EXACT)
def test_box_matches_transformed_pixels(name: str) -> None:
    image = painted(BOX, 80, 100)
    out, boxes, labels = EXACT[name](image, *one_box(*BOX))
    assert len(boxes) == 1 and labels.tolist() == [3]
    np.testing.assert_allclose(mask_box(out), boxes[0], atol=1.0)
    np.testing.assert_allclose(mask_box(out, half_covered=True), boxes[0], atol=0.55)


@pytest.mark.parametrize("angle", [-15.0, 7.0, 30.0, 45.0, 90.0])
def test_rotated_pixels_lie_inside_rotated_box(angle: float) -> None:
    image = painted(BOX, 100, 100)
    out, boxes, _ = rotate(image, *one_box(*BOX), angle_deg=angle)
    found = mask_box(out)
    assert np.all(found[:2] >= boxes[0, :2] - 1.0) and np.all(found[2:] <= boxes[0, 2:] + 1.0)
    found = mask_box(out, half_covered=True)
    assert np.all(found[:2] >= boxes[0, :2] - 0.55) and np.all(found[2:] <= boxes[0, 2:] + 0.55)


# --- photometric -----------------------------------------------------------------------------


def test_salt_and_pepper_fraction_and_values() -> None:
    image = np.full((100, 100, 3), 128, dtype=np.uint8)
    boxes, labels = one_box(1, 2, 3, 4)
    out, out_boxes, _ = salt_and_pepper(image, boxes, labels, np.random.default_rng(4), amount=0.1)
    changed = np.any(out != image, axis=2)
    assert abs(changed.mean() - 0.1) < 0.015  # binomial sd 0.003
    values = out[changed]
    assert set(np.unique(values)) <= {0, 255}
    assert np.all(values.min(axis=1) == values.max(axis=1))  # a whole pixel goes black or white
    assert 0.4 < (values[:, 0] == 255).mean() < 0.6
    np.testing.assert_array_equal(out_boxes, boxes)
    assert (image == 128).all()  # input untouched


def test_lighting_identity_and_effects() -> None:
    image = np.random.default_rng(5).integers(0, 256, (30, 40, 3), dtype=np.uint8)
    np.testing.assert_array_equal(lighting(image, *NO_BOXES)[0], image)
    brighter = lighting(image, *NO_BOXES, brightness=20 / 255)[0].astype(int)
    np.testing.assert_array_equal(brighter, np.minimum(image.astype(int) + 20, 255))
    flat = lighting(image, *NO_BOXES, contrast=0.0)[0]
    assert np.ptp(flat) == 0 and abs(int(flat[0, 0, 0]) - image.mean()) <= 0.5
    dark = lighting(image, *NO_BOXES, gamma=2.0)[0]
    assert np.all(dark <= image)
    red_only = lighting(image, *NO_BOXES, gain=(1.0, 0.0, 0.0))[0]
    np.testing.assert_array_equal(red_only[..., 0], image[..., 0])
    assert not red_only[..., 1:].any()


# --- empty boxes, validation ----------------------------------------------------------------


@pytest.mark.parametrize("name", AUGMENTATIONS)
def test_every_augmentation_handles_no_boxes(name: str) -> None:
    out, boxes, labels = AUGMENTATIONS[name](
        blank(), *NO_BOXES, np.random.default_rng(6), AugmentationConfig()
    )
    assert out.dtype == np.uint8 and out.ndim == 3
    assert boxes.shape == (0, 4) and boxes.dtype == np.float64
    assert labels.shape == (0,) and labels.dtype == np.int64


def test_bad_inputs_raise() -> None:
    with pytest.raises(AugmentationError, match=r"\(H, W, 3\) uint8"):
        hflip(np.zeros((10, 10), dtype=np.uint8), *NO_BOXES)
    with pytest.raises(AugmentationError, match="1 boxes but 2 labels"):
        vflip(blank(), np.zeros((1, 4)), np.zeros(2))
    with pytest.raises(AugmentationError, match="exceeds"):
        crop(blank(), *NO_BOXES, x0=60, y0=0, width=50, height=10)


# --- policy ----------------------------------------------------------------------------------


def test_default_policy_is_model_2() -> None:
    policy = AugmentationPolicy()
    assert set(policy.enabled) == set(MODEL_2) == {"hflip", "random_crop", "salt_and_pepper"}
    assert policy.max_per_batch == 2


def test_choose_draws_zero_one_or_two_enabled_names_evenly() -> None:
    policy = AugmentationPolicy()
    rng = np.random.default_rng(7)
    draws = [policy.choose(rng) for _ in range(3000)]
    counts = Counter(len(names) for names in draws)
    assert set(counts) == {0, 1, 2}
    assert all(abs(counts[k] / 3000 - 1 / 3) < 0.04 for k in range(3))
    assert all(set(names) <= set(MODEL_2) and len(set(names)) == len(names) for names in draws)
    singles = Counter(names[0] for names in draws if len(names) == 1)
    assert set(singles) == set(MODEL_2)


def test_choose_caps_count_at_enabled() -> None:
    policy = AugmentationPolicy(enabled=("vflip",), max_per_batch=2)
    rng = np.random.default_rng(8)
    assert {policy.choose(rng) for _ in range(100)} == {(), ("vflip",)}


def test_unknown_names_raise() -> None:
    with pytest.raises(AugmentationError, match=r"unknown augmentation.*'shear'.*known: .*rotate"):
        AugmentationPolicy(enabled=("hflip", "shear"))
    with pytest.raises(AugmentationError, match="unknown augmentation"):
        AugmentationPolicy().apply(("blur",), blank(), *NO_BOXES, np.random.default_rng(0))
    with pytest.raises(AugmentationError, match="repeat"):
        AugmentationPolicy(enabled=("hflip", "hflip"))


def test_apply_uses_the_fixed_order() -> None:
    image = np.random.default_rng(9).integers(0, 256, (40, 50, 3), dtype=np.uint8)
    boxes, labels = one_box(5, 6, 20, 30)
    policy = AugmentationPolicy()
    got = policy.apply(("salt_and_pepper", "hflip"), image, boxes, labels, np.random.default_rng(1))
    flipped = hflip(image, boxes, labels)
    want = AUGMENTATIONS["salt_and_pepper"](*flipped, np.random.default_rng(1), policy.config)
    for got_array, want_array in zip(got, want, strict=True):
        np.testing.assert_array_equal(got_array, want_array)


def test_all_augmentations_keep_valid_annotations() -> None:
    policy = AugmentationPolicy(enabled=tuple(AUGMENTATIONS), max_per_batch=len(AUGMENTATIONS))
    rng = np.random.default_rng(10)
    boxes = np.array([[5, 5, 40, 30], [50, 20, 95, 70], [0, 60, 100, 80]], dtype=np.float64)
    for _ in range(40):
        names = policy.choose(rng)
        out, kept, labels = policy.apply(names, blank(), boxes, np.arange(3), rng)
        height, width = out.shape[:2]
        ImageAnnotation("augmented", width, height, kept, labels)


def test_config_rejects_inverted_ranges() -> None:
    with pytest.raises(AugmentationError, match=r"low <= high.*scale_range"):
        AugmentationConfig(scale_range=(1.25, 0.8))
