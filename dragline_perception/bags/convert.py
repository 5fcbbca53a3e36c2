"""Between ROS messages and the pipeline's arrays and records, for rosbags message objects.

Inputs (what a stereo bag carries, see ``docs/sample_bag.md``):

* ``sensor_msgs/msg/Image`` with encoding ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8`` or ``mono8``
  (rows may be padded: ``step >= width * channels``), or ``sensor_msgs/msg/CompressedImage`` in
  any format OpenCV decodes (PNG, JPEG), whose pixels are BGR as ``compressed_image_transport``
  writes them; both become RGB uint8 ``(H, W, 3)`` arrays by the node's own decoder,
  :func:`dragline_perception.images.decode_image`.
* ``sensor_msgs/msg/CameraInfo``: ``k`` becomes :class:`PinholeIntrinsics`.
* tilt readings, ``geometry_msgs/msg/Vector3Stamped`` with ``vector.x`` the tilt in radians
  (the node's default), or ``sensor_msgs/msg/JointState`` with ``position[0]``.

Outputs: ``DetectionArray`` and ``MatchedObjectArray`` messages of the package's typestore
(:func:`dragline_perception.interfaces.register`) from the :mod:`dragline_perception.results`
dataclasses, and back. Reading back works on any object with the fields as attributes, so it also
takes ``mcap_ros2``'s decoded messages. Stamps are integer nanoseconds.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, TypeVar

import cv2
import numpy as np
from rosbags.typesys.store import Typestore

from dragline_perception.bags.errors import FrameError
from dragline_perception.images import (
    COMPRESSED_TYPE,
    ENCODINGS,
    IMAGE_TYPE,
    ImageError,
    decode_image,
)
from dragline_perception.ranging.camera import PinholeIntrinsics
from dragline_perception.ranging.errors import RangingError
from dragline_perception.results import (
    Detection,
    DetectionArray,
    Header,
    MatchedObject,
    MatchedObjectArray,
)

__all__ = [
    "IMAGE_ENCODINGS",
    "TILT_TYPES",
    "as_stored",
    "camera_info_intrinsics",
    "camera_info_message",
    "compressed_image_message",
    "detection_array_from_message",
    "detection_array_message",
    "header_message",
    "image_message",
    "matched_array_from_message",
    "matched_array_message",
    "message_to_rgb",
    "stamp_ns",
    "tilt_from_message",
    "tilt_message",
]

#: Image encodings replay decodes (the node's), with their channel counts.
IMAGE_ENCODINGS: dict[str, int] = ENCODINGS
_NS = 1_000_000_000
_FLOAT32_DETECTION = ("score", "xmin", "ymin", "xmax", "ymax")

ResultArray = TypeVar("ResultArray", DetectionArray, MatchedObjectArray)


def stamp_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def header_message(typestore: Typestore, stamp: int, frame_id: str) -> Any:
    """A ``std_msgs/msg/Header`` for a stamp in nanoseconds."""
    time = typestore.types["builtin_interfaces/msg/Time"](
        sec=int(stamp // _NS), nanosec=int(stamp % _NS)
    )
    return typestore.types["std_msgs/msg/Header"](stamp=time, frame_id=frame_id)


def image_message(typestore: Typestore, rgb: np.ndarray, stamp: int, frame_id: str) -> Any:
    """An ``rgb8`` ``sensor_msgs/msg/Image`` of an RGB uint8 ``(H, W, 3)`` array."""
    height, width = rgb.shape[:2]
    return typestore.types["sensor_msgs/msg/Image"](
        header=header_message(typestore, stamp, frame_id),
        height=height,
        width=width,
        encoding="rgb8",
        is_bigendian=0,
        step=3 * width,
        data=np.ascontiguousarray(rgb, dtype=np.uint8).reshape(-1),
    )


def compressed_image_message(
    typestore: Typestore,
    rgb: np.ndarray,
    stamp: int,
    frame_id: str,
    image_format: str = "png",
    jpeg_quality: int = 95,
) -> Any:
    """A ``sensor_msgs/msg/CompressedImage`` (``png`` lossless or ``jpeg``) of an RGB array.

    ``format`` is ``"rgb8; png compressed bgr8"`` (or ``jpeg``), the
    ``compressed_image_transport`` convention: the file holds an ordinary colour image.
    """
    if image_format not in ("png", "jpeg"):
        raise ValueError(f"image_format must be 'png' or 'jpeg', got {image_format!r}")
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if image_format == "jpeg" else []
    ok, encoded = cv2.imencode(
        ".png" if image_format == "png" else ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params
    )
    if not ok:
        raise ValueError(f"OpenCV could not encode a {rgb.shape} image as {image_format}")
    return typestore.types["sensor_msgs/msg/CompressedImage"](
        header=header_message(typestore, stamp, frame_id),
        format=f"rgb8; {image_format} compressed bgr8",
        data=encoded.reshape(-1),
    )


def camera_info_message(
    typestore: Typestore, intrinsics: PinholeIntrinsics, stamp: int, frame_id: str
) -> Any:
    """A ``sensor_msgs/msg/CameraInfo``: ``k`` and ``p`` filled, no distortion, ``r = I``."""
    k = intrinsics
    roi = typestore.types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    return typestore.types["sensor_msgs/msg/CameraInfo"](
        header=header_message(typestore, stamp, frame_id),
        height=k.height,
        width=k.width,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array([k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]),
        r=np.eye(3).reshape(-1),
        p=np.array([k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0]),
        binning_x=0,
        binning_y=0,
        roi=roi,
    )


def tilt_message(typestore: Typestore, tilt_rad: float, stamp: int, frame_id: str) -> Any:
    """A ``geometry_msgs/msg/Vector3Stamped`` tilt reading: ``vector.x`` radians, ``y = z = 0``."""
    vector = typestore.types["geometry_msgs/msg/Vector3"](x=float(tilt_rad), y=0.0, z=0.0)
    return typestore.types["geometry_msgs/msg/Vector3Stamped"](
        header=header_message(typestore, stamp, frame_id), vector=vector
    )


def message_to_rgb(msg: Any, msgtype: str) -> np.ndarray:
    """An Image or CompressedImage message -> RGB uint8 ``(H, W, 3)`` with the node's decoder,
    :func:`dragline_perception.images.decode_image`; raises FrameError with its reason."""
    if msgtype not in (IMAGE_TYPE, COMPRESSED_TYPE):
        raise FrameError(f"{msgtype} is not an image type", "unknown_encoding")
    try:
        return decode_image(msg, compressed=msgtype == COMPRESSED_TYPE)
    except ImageError as err:
        raise FrameError(str(err), err.reason) from err


def camera_info_intrinsics(msg: Any) -> PinholeIntrinsics:
    """CameraInfo ``k``, ``width``, ``height`` -> intrinsics; FrameError ``bad_camera_info``."""
    try:
        return PinholeIntrinsics.from_camera_info_k(list(msg.k), int(msg.width), int(msg.height))
    except RangingError as err:
        raise FrameError(str(err), "bad_camera_info") from err


#: Tilt reading types and how to get the angle (radians) out of each.
TILT_TYPES: dict[str, Callable[[Any], list[float]]] = {
    "geometry_msgs/msg/Vector3Stamped": lambda msg: [float(msg.vector.x)],
    "sensor_msgs/msg/JointState": lambda msg: [float(v) for v in msg.position[:1]],
}


def tilt_from_message(msg: Any, msgtype: str) -> float:
    """The tilt in radians: Vector3Stamped ``vector.x`` or JointState ``position[0]``.

    Raises FrameError ``nan_tilt`` when it is absent or not finite, ``unknown_tilt_type`` for
    another type.
    """
    read = TILT_TYPES.get(msgtype)
    if read is None:
        raise FrameError(
            f"tilt readings of type {msgtype} are not supported (use one of {sorted(TILT_TYPES)})",
            "unknown_tilt_type",
        )
    values = read(msg)
    if not values or not math.isfinite(values[0]):
        raise FrameError(f"tilt reading {values!r} is not a finite angle", "nan_tilt")
    return values[0]


def _detection(typestore: Typestore, detection: Detection) -> Any:
    return typestore.types["dragline_perception/msg/Detection"](**detection.as_record())


def detection_array_message(typestore: Typestore, array: DetectionArray) -> Any:
    """``dragline_perception/msg/DetectionArray`` of a :class:`DetectionArray`."""
    head = array.header
    return typestore.types["dragline_perception/msg/DetectionArray"](
        header=header_message(typestore, head.stamp_ns, head.frame_id),
        camera=array.camera,
        detections=[_detection(typestore, d) for d in array.detections],
    )


def matched_array_message(typestore: Typestore, array: MatchedObjectArray) -> Any:
    """``dragline_perception/msg/MatchedObjectArray`` of a :class:`MatchedObjectArray`."""
    head = array.header
    matched = typestore.types["dragline_perception/msg/MatchedObject"]
    objects = [
        matched(
            **{
                f.name: getattr(obj, f.name)
                for f in dataclasses.fields(obj)
                if f.name not in ("left", "right")
            },
            left=_detection(typestore, obj.left),
            right=_detection(typestore, obj.right),
        )
        for obj in array.objects
    ]
    return typestore.types["dragline_perception/msg/MatchedObjectArray"](
        header=header_message(typestore, head.stamp_ns, head.frame_id), objects=objects
    )


def _header(msg: Any) -> Header:
    return Header(stamp_ns(msg.header.stamp), str(msg.header.frame_id))


def _detection_of(msg: Any) -> Detection:
    return Detection(
        int(msg.class_id),
        str(msg.label),
        *(float(getattr(msg, name)) for name in _FLOAT32_DETECTION),
    )


def detection_array_from_message(msg: Any) -> DetectionArray:
    """A decoded DetectionArray (rosbags or mcap_ros2) -> :class:`DetectionArray`."""
    return DetectionArray(
        _header(msg), str(msg.camera), tuple(_detection_of(d) for d in msg.detections)
    )


def matched_array_from_message(msg: Any) -> MatchedObjectArray:
    """A decoded MatchedObjectArray (rosbags or mcap_ros2) -> :class:`MatchedObjectArray`."""
    objects = tuple(
        MatchedObject(
            class_id=int(obj.class_id),
            label=str(obj.label),
            left=_detection_of(obj.left),
            right=_detection_of(obj.right),
            iou=float(obj.iou),
            left_angle_rad=float(obj.left_angle_rad),
            right_angle_rad=float(obj.right_angle_rad),
            range_m=float(obj.range_m),
            range_sigma_m=float(obj.range_sigma_m),
            perpendicular_distance_m=float(obj.perpendicular_distance_m),
        )
        for obj in msg.objects
    )
    return MatchedObjectArray(_header(msg), objects)


def _f32(value: float) -> float:
    return float(np.float32(value))


def _stored_detection(d: Detection) -> Detection:
    return dataclasses.replace(d, **{name: _f32(getattr(d, name)) for name in _FLOAT32_DETECTION})


def as_stored(array: ResultArray) -> ResultArray:
    """An array with its ``float32`` fields rounded as a message stores them (score, box, IoU),
    so a result compares equal to the same result read back from a bag."""
    if isinstance(array, DetectionArray):
        return dataclasses.replace(
            array, detections=tuple(_stored_detection(d) for d in array.detections)
        )
    objects = tuple(
        dataclasses.replace(
            obj,
            left=_stored_detection(obj.left),
            right=_stored_detection(obj.right),
            iou=_f32(obj.iou),
        )
        for obj in array.objects
    )
    return dataclasses.replace(array, objects=objects)
