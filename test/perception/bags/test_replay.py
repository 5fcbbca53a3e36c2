"""Bag replay: output read by two decoders, equal to the pipeline's records; damage; bad frames."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from rosbags.rosbag2 import StoragePlugin, Writer
from stereo_bag_helpers import (
    SMALL_RIG,
    TruthDetector,
    read_with_mcap_ros2,
    read_with_rosbags,
    same,
    small_cycle,
)

from dragline_perception import interfaces
from dragline_perception.bags import convert
from dragline_perception.bags.errors import BagError, FrameError
from dragline_perception.bags.replay import OUTPUT_TOPICS, main, replay
from dragline_perception.bags.sample import FRAME_IDS, write_sample_bag
from dragline_perception.data.stereo_scenes import cycle_frames
from dragline_perception.detection.config import DragNetConfig
from dragline_perception.detection.model import build_dragnet, save_checkpoint
from dragline_perception.pipeline import PipelineConfig, StereoFrame, StereoPipeline
from dragline_perception.results import DetectionArray, MatchedObjectArray

FRAMES = 24  # 160x120 rgb8: about 2.8 MB, three MCAP chunks


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)
    cv2.setNumThreads(1)


@pytest.fixture(scope="module")
def detector() -> TruthDetector:
    return TruthDetector(SMALL_RIG, small_cycle(FRAMES))


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_sample_bag(
        tmp_path_factory.mktemp("input") / "bag", SMALL_RIG, small_cycle(FRAMES)
    ).path


def _pipeline(detector: TruthDetector, matcher: str = "epipolar") -> StereoPipeline:
    settings = PipelineConfig(baseline_m=SMALL_RIG.baseline_m, matcher=matcher)
    return StereoPipeline(detector, settings)


def _direct_records(detector: TruthDetector, matcher: str) -> list:
    """The results results.py makes for the pipeline run directly on the generated frames."""
    pipeline, names, k = _pipeline(detector, matcher), detector.class_names, SMALL_RIG.intrinsics()
    records = []
    for f in cycle_frames(SMALL_RIG, small_cycle(FRAMES)):
        frame = StereoFrame(
            f.left_image, f.right_image, f.left_tilt_measured_rad, f.right_tilt_measured_rad,
            f.left_stamp_ns, k, k,
        )
        result = pipeline.process(frame)
        left_id, right_id = FRAME_IDS["left"], FRAME_IDS["right"]
        records += [
            DetectionArray.from_detections(result.left, result.left_size, "left",
                                           f.left_stamp_ns, left_id, names),
            MatchedObjectArray.from_result(result, "stereo_rig", names),
            DetectionArray.from_detections(result.right, result.right_size, "right",
                                           f.right_stamp_ns, right_id, names),
        ]
    return [convert.as_stored(r) for r in records]


def _records(messages: list) -> list:
    by_topic = {topic: key for key, (topic, _) in OUTPUT_TOPICS.items()}
    out = []
    for topic, log_time, msg in messages:
        if by_topic[topic] == "matched":
            record = convert.matched_array_from_message(msg)
        else:
            record = convert.detection_array_from_message(msg)
        assert record.header.stamp_ns == log_time
        out.append(record)
    return out


def _order(records: list) -> list:
    """Sorted as replay writes them: by stamp, left before matched before right."""
    rank = {"left": 0, "right": 2}
    return sorted(
        records, key=lambda r: (r.header.stamp_ns, rank.get(getattr(r, "camera", None), 1))
    )


@pytest.mark.parametrize("matcher", ["iou", "epipolar"])
def test_output_decodes_the_same_in_both_readers_and_equals_direct_records(
    tmp_path: Path, bag: Path, detector: TruthDetector, matcher: str
) -> None:
    summary = replay(bag, tmp_path / "out.mcap", _pipeline(detector, matcher), progress=False)
    assert summary.output == tmp_path / "out" and summary.output_mcap.name == "out.mcap"
    assert summary.pairs == FRAMES and summary.dropped == {} and summary.complete
    assert summary.matches >= FRAMES // 2 and summary.ranged == summary.matches
    by_rosbags = _records(read_with_rosbags(summary.output))
    by_mcap_ros2 = _records(read_with_mcap_ros2(summary.output_mcap))
    assert len(by_rosbags) == 3 * FRAMES
    assert same(by_rosbags, by_mcap_ros2)
    assert same(_order(by_rosbags), _order(_direct_records(detector, matcher)))


def test_sqlite3_input_replays_like_mcap(tmp_path: Path, bag: Path, detector) -> None:
    sqlite = write_sample_bag(
        tmp_path / "sqlite", SMALL_RIG, small_cycle(FRAMES), storage="sqlite3"
    ).path
    a = replay(bag, tmp_path / "a", _pipeline(detector), progress=False)
    b = replay(sqlite, tmp_path / "b", _pipeline(detector), progress=False)
    assert same(_records(read_with_rosbags(a.output)), _records(read_with_rosbags(b.output)))


def _damage(source: Path, target: Path, how: str) -> Path:
    shutil.copytree(source, target)
    file = target / f"{source.name}.mcap"
    data = bytearray(file.read_bytes())
    middle = len(data) // 2
    if how == "truncated":
        del data[middle:]
    else:  # overwrite 64 KiB, more than one image message, so record headers are hit
        data[middle : middle + 65536] = b"\xff" * 65536
    file.write_bytes(bytes(data))
    return target


@pytest.mark.parametrize("how", ["truncated", "corrupted"])
def test_damaged_input_keeps_a_valid_output_of_the_pairs_before_the_damage(
    tmp_path: Path, bag: Path, detector: TruthDetector, how: str
) -> None:
    full = replay(bag, tmp_path / "full", _pipeline(detector), progress=False)
    full_records = _records(read_with_rosbags(full.output))
    damaged = _damage(bag, tmp_path / "damaged", how)
    with pytest.raises(BagError, match="damaged") as err:
        replay(damaged, tmp_path / "out", _pipeline(detector), progress=False)
    summary = err.value.summary
    assert not summary.complete and "complete MCAP" in str(err.value)
    assert 0 < summary.pairs < FRAMES
    by_rosbags = _records(read_with_rosbags(summary.output))
    by_mcap_ros2 = _records(read_with_mcap_ros2(summary.output_mcap))
    assert len(by_rosbags) == 3 * summary.pairs
    assert same(by_rosbags, by_mcap_ros2)
    assert same(by_rosbags, full_records[: len(by_rosbags)])


def test_damaged_sqlite3_input_leaves_no_output(tmp_path: Path, detector: TruthDetector) -> None:
    """SQLite reports a damaged file when it opens it, so no pair is processed: a failed start
    removes the output folder it created, and a rerun is not blocked by it."""
    bag = write_sample_bag(tmp_path / "bag", SMALL_RIG, small_cycle(4), storage="sqlite3").path
    db3 = bag / "bag.db3"
    db3.write_bytes(db3.read_bytes()[: db3.stat().st_size // 2])
    with pytest.raises(BagError, match="malformed") as err:
        replay(bag, tmp_path / "out", _pipeline(detector), progress=False)
    assert err.value.summary.pairs == 0 and "no output is left" in str(err.value)
    assert not (tmp_path / "out").exists()


def _joint_state(store, tilt: float, stamp: int):
    header = convert.header_message(store, stamp, "")
    return store.types["sensor_msgs/msg/JointState"](
        header=header, name=["tilt"], position=np.array([tilt]), velocity=np.zeros(0),
        effort=np.zeros(0),
    )


def _write_bad_bag(path: Path) -> None:
    """Six generated pairs; pair 1 has an unknown encoding, 2 a short image, 3 a NaN tilt,
    4 a CameraInfo without calibration (still ranged from the tilts). The left tilts are
    Vector3Stamped, the right ones JointState."""
    store = interfaces.register()
    k = SMALL_RIG.intrinsics()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {}
        for side in ("left", "right"):
            for kind, topic, msgtype in (
                ("tilt", f"/camera/{side}/tilt", TILT_TYPE[side]),
                ("info", f"/camera/{side}/camera_info", "sensor_msgs/msg/CameraInfo"),
                ("image", f"/camera/{side}/image_raw", "sensor_msgs/msg/Image"),
            ):
                conns[side, kind] = writer.add_connection(topic, msgtype, typestore=store)
        for f in cycle_frames(SMALL_RIG, small_cycle(6)):
            for side in ("left", "right"):
                stamp = getattr(f, f"{side}_stamp_ns")
                tilt = getattr(f, f"{side}_tilt_measured_rad")
                image = convert.image_message(store, getattr(f, f"{side}_image"), stamp, side)
                info = convert.camera_info_message(store, k, stamp, side)
                if side == "left" and f.index == 1:
                    image.encoding = "yuv422"
                if side == "right" and f.index == 2:
                    image.data = image.data[:-7]
                if side == "left" and f.index == 3:
                    tilt = math.nan
                if side == "right" and f.index == 4:
                    info.k = np.zeros(9)
                for kind, when, msg in (
                    ("tilt", stamp - 1000, TILT[side](store, tilt, stamp - 1000)),
                    ("info", stamp, info),
                    ("image", stamp, image),
                ):
                    connection = conns[side, kind]
                    writer.write(connection, when, store.serialize_cdr(msg, connection.msgtype))


TILT_TYPE = {"left": "geometry_msgs/msg/Vector3Stamped", "right": "sensor_msgs/msg/JointState"}
TILT = {
    "left": lambda store, tilt, stamp: convert.tilt_message(store, tilt, stamp, "left"),
    "right": _joint_state,
}


def test_bad_frames_are_skipped_and_counted(tmp_path: Path, detector: TruthDetector) -> None:
    _write_bad_bag(tmp_path / "bad")
    summary = replay(tmp_path / "bad", tmp_path / "out", _pipeline(detector), progress=False)
    assert summary.pairs == 3
    assert summary.dropped == {"unknown_encoding": 1, "size_mismatch": 1, "nan_tilt": 1}
    assert summary.notes == {"bad_camera_info": 1}
    assert summary.complete and "dropped  nan_tilt 1, size_mismatch 1" in "\n".join(
        summary.lines()
    )


def test_image_encodings_decode_to_rgb() -> None:
    store = interfaces.register()
    rgb = np.random.default_rng(0).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    msg = convert.image_message(store, rgb, 0, "cam")
    msg.encoding, msg.step = "bgr8", 7 * 3 + 3  # padded rows
    padded = np.zeros((5, 24), np.uint8)
    padded[:, :21] = rgb[:, :, ::-1].reshape(5, 21)
    msg.data = padded.reshape(-1)
    assert np.array_equal(convert.message_to_rgb(msg, "sensor_msgs/msg/Image"), rgb)
    msg.encoding, msg.step, msg.data = "mono8", 7, rgb[:, :, 0].reshape(-1)
    grey = convert.message_to_rgb(msg, "sensor_msgs/msg/Image")
    assert np.array_equal(grey, np.repeat(rgb[:, :, :1], 3, axis=2))
    png = convert.compressed_image_message(store, rgb, 0, "cam", "png")
    assert np.array_equal(convert.message_to_rgb(png, "sensor_msgs/msg/CompressedImage"), rgb)
    png.data = png.data[:10]
    with pytest.raises(FrameError, match="does not decode"):
        convert.message_to_rgb(png, "sensor_msgs/msg/CompressedImage")
    png.data = png.data[:0]
    with pytest.raises(FrameError, match="has no data") as err:
        convert.message_to_rgb(png, "sensor_msgs/msg/CompressedImage")
    assert err.value.code == "undecodable_image"
    alpha = np.full((5, 7, 1), 9, np.uint8)  # the node's rgba8 and bgra8: the same decoder
    msg.encoding, msg.step, msg.data = "bgra8", 28, np.dstack([rgb[:, :, ::-1], alpha]).reshape(-1)
    assert np.array_equal(convert.message_to_rgb(msg, "sensor_msgs/msg/Image"), rgb)


def test_unreadable_inputs_and_existing_output_raise(tmp_path: Path, bag: Path, detector) -> None:
    with pytest.raises(BagError, match="does not exist"):
        replay(tmp_path / "missing", tmp_path / "o1", _pipeline(detector), progress=False)
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="metadata.yaml"):
        replay(tmp_path / "empty", tmp_path / "o2", _pipeline(detector), progress=False)
    (tmp_path / "taken").mkdir()
    with pytest.raises(BagError, match="exists already; rerun with --resume"):
        replay(bag, tmp_path / "taken", _pipeline(detector), progress=False)


def test_replay_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0 and "--matcher" in capsys.readouterr().out
    small = write_sample_bag(tmp_path / "in", SMALL_RIG, small_cycle(2)).path
    torch.manual_seed(0)
    save_checkpoint(tmp_path / "random.pt", build_dragnet(DragNetConfig(width_multiplier=0.25)))
    args = [str(small), "--out", str(tmp_path / "out"), "--model", str(tmp_path / "random.pt")]
    assert main([*args, "--matcher", "epipolar", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "baseline 30.0 m" in printed and "pairs    2" in printed
    assert len(read_with_rosbags(tmp_path / "out")) == 6
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--quiet"])
    assert exit_info.value.code == 1 and "exists already" in capsys.readouterr().err
