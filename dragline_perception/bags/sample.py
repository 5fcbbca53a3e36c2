"""Stereo sample bags of a synthetic dragline cycle, with their ground truth.

``write_sample_bag`` draws a :mod:`dragline_perception.data.stereo_scenes` sequence and writes
it as a rosbag2 folder with rosbags' writer (MCAP storage by default, sqlite3 as an option),
plus ``ground_truth.json`` in the same folder. Per frame and camera (``left``, ``right``):

* ``/camera/<side>/image_raw`` ``sensor_msgs/msg/Image`` ``rgb8`` (``images="raw"``), or
  ``/camera/<side>/image_raw/compressed`` ``sensor_msgs/msg/CompressedImage`` (``"png"``,
  lossless, or ``"jpeg"``), format ``"rgb8; png compressed bgr8"`` as image_transport writes;
* ``/camera/<side>/camera_info`` ``sensor_msgs/msg/CameraInfo`` (``k``, ``p``, ``r = I``, no
  distortion), stamped as the image;
* ``/camera/<side>/tilt`` ``geometry_msgs/msg/Vector3Stamped``: ``vector.x`` is the tilt
  sensor's reading in radians (the interior angle between the baseline and the optical axis,
  ``ranging/camera.py``; ``y = z = 0``), stamped ``tilt_lead_ns`` before the image so that a
  reader holding the latest reading has it when the image arrives.

Header stamps are the capture times (nanoseconds) and each message's log time is its stamp.
The rig's baseline goes into ``metadata.yaml``'s ``custom_data`` as
``dragline_perception.baseline_m``, which ``dragline replay`` uses when no ``--baseline`` is
given. See ``docs/sample_bag.md`` for the contract and the committed sample.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from tqdm import tqdm

from dragline_perception import interfaces
from dragline_perception.bags import convert
from dragline_perception.bags.errors import BagError
from dragline_perception.bags.ground_truth import (
    GROUND_TRUTH_FILE,
    frame_truth,
    ground_truth_document,
    write_ground_truth,
)
from dragline_perception.bags.reading import BASELINE_KEY
from dragline_perception.data.stereo_scenes import CycleConfig, RigConfig, cycle_frames

__all__ = [
    "BASELINE_KEY",
    "IMAGE_TRANSPORTS",
    "SAMPLE_BAG",
    "STORAGES",
    "SampleBag",
    "main",
    "write_sample_bag",
]

#: The committed sample (``dragline_perception/sample_data/stereo_cycle``).
SAMPLE_BAG = Path(__file__).resolve().parent.parent / "sample_data" / "stereo_cycle"
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
IMAGE_TRANSPORTS = ("raw", "png", "jpeg")
FRAME_IDS = {"left": "left_camera_optical_frame", "right": "right_camera_optical_frame"}


@dataclass(frozen=True)
class SampleBag:
    """What :func:`write_sample_bag` wrote: the folder, its ground truth, counts and size."""

    path: Path
    ground_truth: Path
    storage: str
    images: str
    frames: int
    messages: int
    size_bytes: int


def _image_topic(side: str, images: str) -> tuple[str, str]:
    base = f"/camera/{side}/image_raw"
    if images == "raw":
        return base, "sensor_msgs/msg/Image"
    return base + "/compressed", "sensor_msgs/msg/CompressedImage"


def write_sample_bag(
    out: str | Path,
    rig: RigConfig | None = None,
    cycle: CycleConfig | None = None,
    seed: int = 0,
    *,
    storage: str = "mcap",
    images: str = "raw",
    jpeg_quality: int = 95,
    progress: bool = False,
) -> SampleBag:
    """Write a stereo cycle bag to the new folder ``out`` (it must not exist).

    Args:
        out: the rosbag2 folder to create; ``ground_truth.json`` goes inside it.
        rig, cycle, seed: the scene (:func:`~dragline_perception.data.stereo_scenes.cycle_frames`).
        storage: ``"mcap"`` or ``"sqlite3"``.
        images: ``"raw"`` (``rgb8`` Image), ``"png"`` or ``"jpeg"`` (CompressedImage).
        jpeg_quality: JPEG quality 1-100.
        progress: show a progress bar.
    """
    if storage not in STORAGES:
        raise ValueError(f"storage must be one of {sorted(STORAGES)}, got {storage!r}")
    if images not in IMAGE_TRANSPORTS:
        raise ValueError(f"images must be one of {IMAGE_TRANSPORTS}, got {images!r}")
    rig = RigConfig() if rig is None else rig
    cycle = CycleConfig() if cycle is None else cycle
    out = Path(out)
    if out.exists():
        raise BagError(f"{out} exists already; remove it or choose another folder")
    typestore = interfaces.register()
    intrinsics = rig.intrinsics()
    truths = []
    # the bag is written inside a hidden sibling folder and moved into place whole, so a kill
    # leaves no half bag at ``out`` (rosbags names the storage file after the bag's folder,
    # hence the folder of the same name inside the scratch folder)
    out.parent.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        bag = _write_bag(scratch / out.name, rig, cycle, seed, storage, images, jpeg_quality,
                         progress, typestore, intrinsics, truths)  # fmt: skip
        os.replace(scratch / out.name, out)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return SampleBag(out, out / GROUND_TRUTH_FILE, storage, images, bag.frames, bag.messages,
                     bag.size_bytes)  # fmt: skip


def _write_bag(out, rig, cycle, seed, storage, images, jpeg_quality, progress, typestore,
               intrinsics, truths) -> SampleBag:  # fmt: skip
    messages = 0
    with Writer(out, version=9, storage_plugin=STORAGES[storage]) as writer:
        writer.set_custom_data(BASELINE_KEY, repr(float(rig.baseline_m)))
        connections = {}
        for side in ("left", "right"):
            topic, msgtype = _image_topic(side, images)
            connections[side, "image"] = writer.add_connection(topic, msgtype, typestore=typestore)
            connections[side, "info"] = writer.add_connection(
                f"/camera/{side}/camera_info", "sensor_msgs/msg/CameraInfo", typestore=typestore
            )
            connections[side, "tilt"] = writer.add_connection(
                f"/camera/{side}/tilt", "geometry_msgs/msg/Vector3Stamped", typestore=typestore
            )
        frames = cycle_frames(rig, cycle, seed)
        for frame in tqdm(frames, total=cycle.frames, desc="sample", disable=not progress):
            stamped = []
            for side in ("left", "right"):
                image = frame.left_image if side == "left" else frame.right_image
                stamp = getattr(frame, f"{side}_stamp_ns")
                tilt_stamp = getattr(frame, f"{side}_tilt_stamp_ns")
                tilt = getattr(frame, f"{side}_tilt_measured_rad")
                frame_id = FRAME_IDS[side]
                if images == "raw":
                    image_msg = convert.image_message(typestore, image, stamp, frame_id)
                else:
                    image_msg = convert.compressed_image_message(
                        typestore, image, stamp, frame_id, images, jpeg_quality
                    )
                stamped += [
                    (tilt_stamp, 0, side, "tilt",
                     convert.tilt_message(typestore, tilt, tilt_stamp, frame_id)),
                    (stamp, 1, side, "info",
                     convert.camera_info_message(typestore, intrinsics, stamp, frame_id)),
                    (stamp, 2, side, "image", image_msg),
                ]
            for stamp, _, side, kind, msg in sorted(stamped, key=lambda item: item[:2]):
                connection = connections[side, kind]
                writer.write(
                    connection, stamp, typestore.serialize_cdr(msg, connection.msgtype)
                )
                messages += 1
            truths.append(frame_truth(frame))
    bag_info = {
        "storage": storage,
        "images": images,
        "jpeg_quality": jpeg_quality if images == "jpeg" else None,
        "topics": {f"{side}_{kind}": c.topic for (side, kind), c in connections.items()},
        "frame_ids": FRAME_IDS,
    }
    gt_path = out / GROUND_TRUTH_FILE
    write_ground_truth(gt_path, ground_truth_document(rig, cycle, seed, truths, bag_info))
    size = sum(p.stat().st_size for p in out.iterdir() if p.is_file())
    return SampleBag(out, gt_path, storage, images, len(truths), messages, size)


def _remove_bag(path: Path) -> None:
    """Remove a folder this command wrote (only its known files, then the folder)."""
    known = {"metadata.yaml", GROUND_TRUTH_FILE}
    files = list(path.iterdir())
    strangers = [p for p in files if p.name not in known and p.suffix not in (".mcap", ".db3")]
    if strangers or any(p.is_dir() for p in files):
        raise BagError(
            f"{path} holds more than a sample bag ({sorted(p.name for p in strangers)}); "
            "not removing it"
        )
    for file in files:
        file.unlink()
    path.rmdir()


def main(argv: list[str] | None = None) -> int:
    """``dragline sample-bag``: write a stereo sample bag and its ground truth."""
    parser = argparse.ArgumentParser(
        prog="dragline sample-bag",
        description="Write a stereo rosbag2 of a synthetic dragline cycle (two tilted cameras, "
        "tilt readings, camera infos) with ground_truth.json inside the bag folder.",
        epilog="The committed sample: dragline sample-bag --out "
        "dragline_perception/sample_data/stereo_cycle --frames 100 --size 320 240 "
        "--images jpeg --seed 0 --overwrite",
    )
    parser.add_argument("--out", required=True, type=Path, help="bag folder to create")
    parser.add_argument("--frames", type=int, default=50, help="stereo pairs (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    parser.add_argument("--storage", choices=sorted(STORAGES), default="mcap")
    parser.add_argument(
        "--images", choices=IMAGE_TRANSPORTS, default="raw",
        help="raw rgb8 Image, or CompressedImage png / jpeg (default raw)",
    )
    parser.add_argument("--jpeg-quality", type=int, default=95, help="1-100 (default 95)")
    parser.add_argument(
        "--size", type=int, nargs=2, default=(640, 480), metavar=("W", "H"),
        help="image size, pixels (default 640 480)",
    )
    parser.add_argument("--baseline", type=float, default=RigConfig.baseline_m,
                        help=f"metres (default {RigConfig.baseline_m})")
    parser.add_argument("--hfov", type=float, default=math.degrees(RigConfig.hfov_rad),
                        help="horizontal field of view, degrees (default %(default).0f)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing sample bag folder at --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error(f"--frames must be >= 1, got {args.frames}")
    if not 1 <= args.jpeg_quality <= 100:
        parser.error(f"--jpeg-quality must be in 1..100, got {args.jpeg_quality}")
    try:
        rig = RigConfig(
            baseline_m=args.baseline,
            width=args.size[0],
            height=args.size[1],
            hfov_rad=math.radians(args.hfov),
        )
        if args.overwrite and args.out.exists():
            _remove_bag(args.out)
        bag = write_sample_bag(
            args.out, rig, CycleConfig(frames=args.frames), args.seed,
            storage=args.storage, images=args.images, jpeg_quality=args.jpeg_quality,
            progress=not args.quiet,
        )
    except (BagError, ValueError) as err:
        parser.exit(1, f"dragline sample-bag: error: {err}\n")
    print(
        f"wrote {bag.frames} stereo pairs ({bag.messages} messages, {bag.size_bytes / 1e6:.2f} MB, "
        f"{bag.storage}, images {bag.images}) to {bag.path}; ground truth {bag.ground_truth}"
    )
    return 0
