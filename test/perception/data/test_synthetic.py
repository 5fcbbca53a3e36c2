"""Synthetic scenes: exact boxes, determinism, balance, labelling policy, dataset and command."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from dragline_perception.cli import main as dragline_main
from dragline_perception.data.synthetic import (
    Blur,
    Lighting,
    PlacedObject,
    SceneConfig,
    SceneLayout,
    TerrainRegion,
    dataset_scene,
    generate_scene,
    main,
    render_layout,
    render_scene,
    sample_layout,
    save_scene_grid,
    write_dataset,
)
from dragline_perception.data.synthetic_layout import FORMATION_CLASS_IDS, OBJECT_CLASS_IDS
from dragline_perception.data.synthetic_sprites import ASPECT
from dragline_perception.data.synthetic_textures import formation_texture
from dragline_perception.data.voc import read_voc_folder
from dragline_perception.detection.classes import CLASS_NAMES, NUM_CLASSES, class_id

PLAIN = dict(lighting=Lighting(), blur=Blur(), noise_sigma=0.0)  # no post effects


def _extent(mask: np.ndarray) -> tuple[int, int, int, int]:
    """Tight ``[xmin, xmax) x [ymin, ymax)`` of a boolean mask, by numpy alone."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    return cols[0], rows[0], cols[-1] + 1, rows[-1] + 1


def test_image_is_rgb_uint8_of_the_asked_size() -> None:
    image, annotation = generate_scene(3, width=160, height=120)
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert (annotation.width, annotation.height) == (160, 120)
    assert annotation.filename == "scene_3.png"


def test_same_seed_same_scene_other_seed_other_scene() -> None:
    image_a, ann_a = generate_scene(11, 128, 128)
    image_b, ann_b = generate_scene(11, 128, 128)
    image_c, _ = generate_scene(12, 128, 128)
    assert np.array_equal(image_a, image_b)
    assert np.array_equal(ann_a.boxes, ann_b.boxes)
    assert np.array_equal(ann_a.labels, ann_b.labels)
    assert not np.array_equal(image_a, image_c)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_each_object_box_is_the_extent_of_the_pixels_it_changed(seed: int) -> None:
    # Independent of the id map: remove one object, see which pixels change.
    layout = replace(sample_layout(np.random.default_rng(seed), 200, 150), **PLAIN)
    scene = render_scene(layout, 200, 150)
    n_terrain = len(layout.terrain)
    for k in range(len(layout.objects)):
        without = replace(layout, objects=layout.objects[:k] + layout.objects[k + 1 :])
        changed = np.any(render_layout(without, 200, 150)[0] != scene.image, axis=2)
        rows = np.flatnonzero(scene.annotated_items == n_terrain + k)
        if not changed.any():
            assert len(rows) == 0  # hidden entirely: dropped
            continue
        assert len(rows) == 1
        assert tuple(scene.annotation.boxes[rows[0]]) == _extent(changed)
        assert scene.annotation.labels[rows[0]] == layout.objects[k].class_id


@pytest.mark.parametrize("seed", [7, 8, 9])
def test_every_box_is_the_extent_of_its_visible_mask(seed: int) -> None:
    scene = render_scene(sample_layout(np.random.default_rng(seed), 180, 140), 180, 140)
    for box, item in zip(scene.annotation.boxes, scene.annotated_items, strict=True):
        assert tuple(box) == _extent(scene.ids == item + 1)
    shown = set(np.unique(scene.ids)) - {0}
    assert shown == {int(i) + 1 for i in scene.annotated_items}  # nothing visible unlabelled


def test_box_is_clipped_to_the_image_and_matches_a_hand_placed_object() -> None:
    human = class_id("Human")
    layout = SceneLayout(
        terrain=(TerrainRegion(class_id("Fmn_A"), 1),),
        objects=(PlacedObject(human, (5.0, 50.0), 60.0), PlacedObject(human, (60.0, 50.0), 60.0)),
    )
    scene = render_scene(layout, 100, 100)
    boxes = scene.annotation.boxes
    assert list(scene.annotation.labels) == [class_id("Fmn_A"), human, human]
    assert tuple(boxes[0]) == (0, 0, 100, 100)
    assert boxes[1][0] == 0  # cut by the left border
    # The figure spans y in [0, 1] of its 60 px frame centred at y = 50: rows 20..80.
    assert boxes[2][1] == pytest.approx(20, abs=1) and boxes[2][3] == pytest.approx(80, abs=1)
    width = boxes[2][2] - boxes[2][0]
    assert 0.25 * 60 < width < 0.45 * 60  # a person is narrow


def test_hidden_object_is_dropped_and_mostly_hidden_one_is_difficult() -> None:
    bucket, human = class_id("Dragline Bucket"), class_id("Human")
    terrain = (TerrainRegion(class_id("Fmn_B"), 2),)
    front = PlacedObject(bucket, (100.0, 100.0), 160.0)
    hidden = SceneLayout(terrain, (PlacedObject(human, (100.0, 110.0), 30.0), front))
    assert list(render_scene(hidden, 200, 200).annotation.labels) == [class_id("Fmn_B"), bucket]
    peeking = SceneLayout(terrain, (PlacedObject(human, (100.0, 85.0), 90.0), front))
    scene = render_scene(peeking, 200, 200)
    assert list(scene.annotation.labels) == [class_id("Fmn_B"), human, bucket]
    assert scene.visible_fraction[1] < 0.4
    assert list(scene.annotation.difficult) == [False, True, False]


def test_effects_change_pixels_but_not_labels() -> None:
    layout = sample_layout(np.random.default_rng(5), 120, 120)
    plain = render_scene(replace(layout, **PLAIN), 120, 120)
    for effect in (
        dict(lighting=Lighting(gain=0.7, contrast=1.1, temperature=0.1, gradient=0.3)),
        dict(blur=Blur("gaussian", 1.2)),
        dict(blur=Blur("motion", 7.0, 30.0)),
        dict(noise_sigma=5.0, noise_seed=3),
    ):
        scene = render_scene(replace(layout, **{**PLAIN, **effect}), 120, 120)
        assert not np.array_equal(scene.image, plain.image), effect
        assert np.array_equal(scene.annotation.boxes, plain.annotation.boxes)
    with pytest.raises(ValueError, match="unknown blur kind"):
        render_scene(replace(layout, blur=Blur("box", 3.0)), 120, 120)


def test_classes_appear_about_equally_often_over_300_scenes() -> None:
    counts = np.zeros(NUM_CLASSES, dtype=int)
    for seed in range(300):
        np.add.at(counts, generate_scene(seed, 128, 128)[1].labels, 1)
    mean = counts.mean()
    assert np.all(counts > 0.65 * mean) and np.all(counts < 1.35 * mean), dict(
        zip(CLASS_NAMES, counts, strict=True)
    )


def test_layouts_hold_the_configured_counts_and_scales() -> None:
    config = SceneConfig(min_objects=2, max_objects=3)
    rng = np.random.default_rng(0)
    for _ in range(100):
        layout = sample_layout(rng, 300, 200, config)
        assert 2 <= len(layout.objects) <= 3 and 1 <= len(layout.terrain) <= 3
        assert {r.class_id for r in layout.terrain} <= set(FORMATION_CLASS_IDS)
        assert len({r.class_id for r in layout.terrain}) == len(layout.terrain)
        for obj in layout.objects:
            assert obj.class_id in OBJECT_CLASS_IDS
            cap = 0.95 * 300 / ASPECT[obj.class_id]  # wide machines are capped to fit
            assert min(0.12 * 200, cap) - 1e-9 <= obj.height_px <= min(0.70 * 200, cap) + 1e-9
        bottoms = [o.centre_xy_px[1] + o.height_px / 2 for o in layout.objects]
        assert bottoms == sorted(bottoms)  # painter's order: far (high) first


def test_config_rejects_bad_ranges() -> None:
    with pytest.raises(ValueError, match="min_objects"):
        SceneConfig(min_objects=5, max_objects=2)
    with pytest.raises(ValueError, match="height_fraction"):
        SceneConfig(min_height_fraction=0.8, max_height_fraction=0.5)


def _features(patch: np.ndarray) -> np.ndarray:
    """Mean colour, contrast and the directions of its edges: a tiny texture descriptor."""
    grey = patch.mean(axis=2)
    return np.concatenate(
        [
            patch.reshape(-1, 3).mean(axis=0) / 255,
            [grey.std() / 64],
            [np.abs(np.diff(grey, axis=0)).mean() / 32, np.abs(np.diff(grey, axis=1)).mean() / 32],
        ]
    )


def test_formation_textures_are_told_apart_by_a_nearest_centroid_rule() -> None:
    def patch(cls: int, seed: int) -> np.ndarray:
        texture = formation_texture(cls, seed, 32, 32)
        return cv2.resize(np.clip(texture, 0, 255), (64, 64))

    centroids = np.array(
        [np.mean([_features(patch(c, s)) for s in range(8)], axis=0) for c in FORMATION_CLASS_IDS]
    )
    hits = [
        np.argmin(np.linalg.norm(centroids - _features(patch(c, s)), axis=1)) == i
        for i, c in enumerate(FORMATION_CLASS_IDS)
        for s in range(100, 110)
    ]
    assert np.mean(hits) >= 0.9


def test_write_dataset_writes_images_and_labelimg_files(tmp_path) -> None:
    written = write_dataset(tmp_path, 3, seed=4, width=96, height=80, progress=False)
    read = read_voc_folder(tmp_path / "annotations")
    assert [a.filename for a in read] == ["000000.png", "000001.png", "000002.png"]
    for index, (mine, back) in enumerate(zip(written, read, strict=True)):
        image = cv2.cvtColor(
            cv2.imread(str(tmp_path / "images" / back.filename)), cv2.COLOR_BGR2RGB
        )
        expected_image, expected = dataset_scene(4, index, 96, 80)
        assert np.array_equal(image, expected_image)  # PNG is lossless
        assert np.array_equal(back.boxes, mine.boxes) and np.array_equal(back.boxes, expected.boxes)
        assert np.array_equal(back.labels, mine.labels)
        assert np.array_equal(back.difficult, mine.difficult)
    with pytest.raises(ValueError, match="image_format"):
        write_dataset(tmp_path, 1, image_format="bmp", progress=False)


def test_synth_command_through_the_dragline_cli(tmp_path, capsys) -> None:
    out = tmp_path / "set"
    grid = tmp_path / "grid.png"
    argv = ["synth", "--out", str(out), "--count", "2", "--seed", "1", "--size", "64x48"]
    assert dragline_main([*argv, "--format", "jpg", "--quiet", "--grid", str(grid)]) == 0
    assert sorted(p.name for p in (out / "images").iterdir()) == ["000000.jpg", "000001.jpg"]
    annotations = read_voc_folder(out / "annotations")
    assert [(a.width, a.height) for a in annotations] == [(64, 48), (64, 48)]
    assert cv2.imread(str(out / "images" / "000001.jpg")).shape == (48, 64, 3)
    assert cv2.imread(str(grid)).shape == (96, 192, 3)
    assert "wrote 2 scenes" in capsys.readouterr().out


def test_synth_help_and_bad_size(capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    assert "--out" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["--out", "x", "--size", "ten"])
    assert "size must be N or WxH" in capsys.readouterr().err


def test_grid_png_is_small(tmp_path) -> None:
    scenes = [generate_scene(seed, 100, 100) for seed in range(6)]
    path = save_scene_grid(tmp_path / "g.png", scenes)
    assert cv2.imread(str(path)).shape == (200, 300, 3)
