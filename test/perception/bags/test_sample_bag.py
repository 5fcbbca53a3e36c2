"""Stereo scenes and sample bags: geometry against ranging, the cycle, bag round trips, command."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from stereo_bag_helpers import SMALL_RIG, read_with_mcap_ros2, read_with_rosbags, small_cycle

from dragline_perception.bags.convert import stamp_ns
from dragline_perception.bags.errors import BagError
from dragline_perception.bags.frames import StereoPairs
from dragline_perception.bags.ground_truth import frame_truth, read_ground_truth
from dragline_perception.bags.reading import BagReader, bag_custom_data
from dragline_perception.bags.sample import SAMPLE_BAG, main, write_sample_bag
from dragline_perception.cli import main as dragline_main
from dragline_perception.data.stereo_scenes import (
    OBJECT_HEIGHT_M,
    CycleConfig,
    RigConfig,
    cycle_frames,
)
from dragline_perception.detection.classes import class_id
from dragline_perception.evaluation.video import PHASES
from dragline_perception.ranging.camera import StereoGeometry
from dragline_perception.ranging.triangulation import triangulate

BUCKET = class_id("Dragline Bucket")


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    cv2.setNumThreads(1)


@pytest.fixture(scope="module")
def frames() -> list:
    return list(cycle_frames(RigConfig(), CycleConfig(frames=15), seed=3))


def test_true_boxes_triangulate_to_the_true_range(frames: list) -> None:
    """Independent check of the generator against ranging: the centres of the projected boxes
    with the true tilts give the true range (and the true position) through eq. 4.18."""
    rig = RigConfig()
    checked = 0
    for frame in frames:
        k = rig.intrinsics()
        geometry = StereoGeometry(rig.baseline_m, k, k, frame.left_tilt_rad, frame.right_tilt_rad)
        for obj in frame.objects:
            if obj.left is None or obj.right is None:
                continue
            centres = [0.5 * (v.projected_box[0] + v.projected_box[2]) / rig.width
                       for v in (obj.left, obj.right)]
            theta1, theta2 = geometry.ray_angles_normalized(*centres)
            ranged = triangulate(theta1, theta2, rig.baseline_m)
            x, y, _ = obj.position_m
            assert ranged.range_m == pytest.approx(obj.range_m, rel=1e-6)
            assert obj.range_m == pytest.approx(math.hypot(x, y), rel=1e-12)
            assert ranged.perpendicular_distance_m == pytest.approx(y, rel=1e-6)
            assert ranged.offset_m == pytest.approx(x, abs=1e-6 * obj.range_m)
            checked += 1
    assert checked >= 20


def test_drawn_size_follows_the_pinhole_model(frames: list) -> None:
    focal = RigConfig().intrinsics().fy
    for obj in (o for f in frames for o in f.objects):
        for view in (obj.left, obj.right):
            if view is not None:
                height_m = OBJECT_HEIGHT_M[obj.class_id]
                assert view.height_px == pytest.approx(focal * height_m / view.depth_m)
                box = view.projected_box
                assert box[3] - box[1] == pytest.approx(view.height_px)
                inside = box[0] >= 0 and box[1] >= 0 and box[2] <= 640 and box[3] <= 480
                if inside and view.visible_box is not None and view.visible_fraction == 1.0:
                    # the drawn silhouette lies in its frame and fills most of its height
                    visible, frame = np.array(view.visible_box), np.array(box)
                    slack = 1.0 + 0.05 * view.height_px
                    assert np.all(visible[:2] >= frame[:2] - slack)
                    assert np.all(visible[2:] <= frame[2:] + slack)
                    assert visible[3] - visible[1] > 0.85 * view.height_px - 1.0


def test_cycle_goes_through_the_five_phases_with_the_bucket_moving() -> None:
    frames = list(cycle_frames(SMALL_RIG, small_cycle(25), seed=0))
    phases = [f.phase for f in frames]
    assert [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]] == list(PHASES)
    bucket = {f.phase: [] for f in frames}
    for frame in frames:
        bucket[frame.phase] += [o.position_m for o in frame.objects if o.class_id == BUCKET]
    ground = OBJECT_HEIGHT_M[BUCKET] / 2
    assert all(z == pytest.approx(ground) for _, _, z in bucket["loading"])
    loading_y = [y for _, y, _ in bucket["loading"]]
    assert loading_y[0] - loading_y[-1] > 15  # dragged toward the machine
    assert bucket["hoisting"][-1][2] > ground + 5  # hoisted
    swing_x = [x for x, _, _ in bucket["post-load swing"]]
    assert swing_x[-1] - swing_x[0] > 15  # swung to the dump side
    tilts = np.array([f.left_tilt_rad for f in frames])
    assert np.ptp(tilts) > math.radians(20)  # the cameras re-aim at the bucket
    noise = np.array([f.left_tilt_measured_rad - f.left_tilt_rad for f in frames])
    assert 0 < np.abs(noise).max() < 5 * SMALL_RIG.tilt_noise_rad
    stamps = np.array([f.left_stamp_ns for f in frames])
    assert np.all(np.diff(stamps) > 0)
    assert all(f.right_stamp_ns - f.left_stamp_ns == 2_000_000 for f in frames)
    assert all(f.left_tilt_stamp_ns < f.left_stamp_ns for f in frames)
    static = [o.position_m for f in frames for o in f.objects if o.object_id == 0]
    assert len(set(static)) == 1  # the standing equipment stands still


def test_same_seed_same_sequence_other_seed_other() -> None:
    a = list(cycle_frames(SMALL_RIG, small_cycle(3), seed=5))
    b = list(cycle_frames(SMALL_RIG, small_cycle(3), seed=5))
    c = list(cycle_frames(SMALL_RIG, small_cycle(3), seed=6))
    assert all(np.array_equal(x.left_image, y.left_image) for x, y in zip(a, b, strict=True))
    assert [frame_truth(x) for x in a] == [frame_truth(y) for y in b]
    assert not np.array_equal(a[0].right_image, c[0].right_image)


def _fields(topic: str, msg) -> tuple:
    head = (stamp_ns(msg.header.stamp), str(msg.header.frame_id))
    if topic.endswith("image_raw"):
        data = bytes(np.asarray(bytearray(msg.data) if isinstance(msg.data, bytes) else msg.data,
                                dtype=np.uint8))
        return head + (msg.height, msg.width, msg.encoding, msg.is_bigendian, msg.step, data)
    if topic.endswith("camera_info"):
        return head + (msg.height, msg.width, msg.distortion_model, *map(tuple, (
            msg.d, msg.k, msg.r, msg.p)))
    return head + (msg.vector.x, msg.vector.y, msg.vector.z)


def test_bag_reads_the_same_with_rosbags_and_mcap_ros2(tmp_path: Path) -> None:
    bag = write_sample_bag(tmp_path / "bag", SMALL_RIG, small_cycle(4), seed=1)
    mcap_file = bag.path / "bag.mcap"
    by_rosbags = read_with_rosbags(bag.path)
    by_mcap = read_with_mcap_ros2(mcap_file)
    assert len(by_rosbags) == len(by_mcap) == bag.messages == 4 * 6
    for (topic_a, time_a, msg_a), (topic_b, time_b, msg_b) in zip(
        by_rosbags, by_mcap, strict=True
    ):
        assert (topic_a, time_a) == (topic_b, time_b)
        assert _fields(topic_a, msg_a) == _fields(topic_b, msg_b)
        assert time_a == stamp_ns(msg_a.header.stamp)  # log time is the header stamp
    generated = list(cycle_frames(SMALL_RIG, small_cycle(4), seed=1))
    images = [m for t, _, m in by_rosbags if t == "/camera/right/image_raw"]
    for frame, msg in zip(generated, images, strict=True):
        assert msg.encoding == "rgb8"
        assert np.array_equal(msg.data.reshape(120, 160, 3), frame.right_image)
    tilts = [m.vector.x for t, _, m in by_rosbags if t == "/camera/left/tilt"]
    assert tilts == [f.left_tilt_measured_rad for f in generated]
    assert bag_custom_data(bag.path)["dragline_perception.baseline_m"] == "30.0"


@pytest.mark.parametrize(("storage", "images"), [("sqlite3", "png"), ("mcap", "jpeg")])
def test_other_storage_and_compressed_images_read_back(
    tmp_path: Path, storage: str, images: str
) -> None:
    bag = write_sample_bag(
        tmp_path / "bag", SMALL_RIG, small_cycle(3), seed=2, storage=storage, images=images
    )
    assert (bag.path / f"bag.{'db3' if storage == 'sqlite3' else 'mcap'}").is_file()
    generated = list(cycle_frames(SMALL_RIG, small_cycle(3), seed=2))
    with BagReader(bag.path) as reader:
        assert reader.topics["/camera/left/image_raw/compressed"] == (
            "sensor_msgs/msg/CompressedImage"
        )
        pairs = StereoPairs(reader)
        read = list(pairs)
    assert len(read) == 3 and not pairs.dropped and not pairs.notes
    for frame, pair in zip(generated, read, strict=True):
        assert pair.frame.stamp_ns == frame.left_stamp_ns
        assert pair.right_stamp_ns == frame.right_stamp_ns
        assert pair.frame.right_tilt_rad == frame.right_tilt_measured_rad
        assert pair.frame.left_intrinsics == SMALL_RIG.intrinsics()
        error = np.abs(pair.frame.left_image.astype(int) - frame.left_image).mean()
        assert error == 0 if images == "png" else error < 4  # png is lossless


def test_ground_truth_file_round_trips(tmp_path: Path) -> None:
    bag = write_sample_bag(tmp_path / "bag", SMALL_RIG, small_cycle(4), seed=4)
    truth = read_ground_truth(bag.path)
    generated = [frame_truth(f) for f in cycle_frames(SMALL_RIG, small_cycle(4), seed=4)]
    assert list(truth.frames) == generated
    assert truth.rig == SMALL_RIG and truth.left_intrinsics == SMALL_RIG.intrinsics()
    assert truth.document["bag"]["topics"]["left_image"] == "/camera/left/image_raw"
    with pytest.raises(BagError, match="ground truth"):
        read_ground_truth(tmp_path)


def test_sample_bag_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        dragline_main(["sample-bag", "--help"])
    assert exit_info.value.code == 0
    assert "--storage" in capsys.readouterr().out
    out = tmp_path / "cli"
    args = ["--out", str(out), "--frames", "2", "--size", "64", "48", "--quiet"]
    assert main(args) == 0
    assert "wrote 2 stereo pairs" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    assert exit_info.value.code == 1
    assert "exists already" in capsys.readouterr().err
    assert main([*args, "--overwrite", "--storage", "sqlite3"]) == 0
    assert (out / "cli.db3").is_file() and not (out / "cli.mcap").exists()


@pytest.mark.skipif(not SAMPLE_BAG.is_dir(), reason="the committed sample is not generated yet")
def test_committed_sample_is_small_and_complete() -> None:
    size = sum(p.stat().st_size for p in SAMPLE_BAG.iterdir())
    assert size < 8e6
    truth = read_ground_truth(SAMPLE_BAG)
    assert {f.phase for f in truth.frames} == set(PHASES)
    with BagReader(SAMPLE_BAG) as reader:
        assert reader.counts["/camera/left/image_raw/compressed"] == len(truth.frames)
