"""Faults lose nothing: ``dragline replay`` stopped by a bad image, a signal or a non-bag input.

Real bags are written and read back, by the repo's reader and by two independent ones
(rosbags' AnyReader and mcap_ros2); signals go to a real ``dragline replay`` process by PID.
The detector is the bundled model on small generated bags, so pairs have real detections.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import Any

import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from dragline_perception import interfaces
from dragline_perception.bags import convert
from dragline_perception.bags.reading import bag_custom_data
from dragline_perception.bags.replay import OUTPUT_TOPICS, kept_pairs, main
from dragline_perception.bags.sample import write_sample_bag
from dragline_perception.data.stereo_scenes import CycleConfig, RigConfig
from dragline_perception.detection.detector import BUNDLED_MODEL

pytestmark = pytest.mark.skipif(not BUNDLED_MODEL.exists(), reason="no bundled model")

RIG = RigConfig(width=160, height=120)
FRAMES = 60  # at about 13 pairs/s on one CPU thread: seconds of work to interrupt
DRAGLINE = Path(sys.executable).parent / "dragline"
_BY_TOPIC = {topic: key for key, (topic, _) in OUTPUT_TOPICS.items()}


def _records(messages: list[tuple[str, Any]]) -> list[Any]:
    out = []
    for topic, msg in messages:
        read = (
            convert.matched_array_from_message
            if _BY_TOPIC[topic] == "matched"
            else convert.detection_array_from_message
        )
        out.append(read(msg))
    return out


def _by_rosbags(folder: Path) -> list[Any]:
    with AnyReader([folder]) as reader:
        return _records(
            [(c.topic, reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages()]
        )


def _by_mcap_ros2(file: Path) -> list[dict]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from mcap_ros2.reader import read_ros2_messages

        return _records([(m.channel.topic, m.ros_msg) for m in read_ros2_messages(file)])


def _same(a: Any, b: Any) -> bool:
    """Deep equality of results (compared as records), NaN equal to NaN."""
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return type(a) is type(b) and _same(a.as_record(), b.as_record())
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _sorted(records: list[Any]) -> list[Any]:
    """By stamp, left before matched before right (the order of an indexed read)."""
    rank = {"left": 0, "right": 2}
    return sorted(
        records, key=lambda r: (r.header.stamp_ns, rank.get(getattr(r, "camera", None), 1))
    )


def _pairs_in(folder: Path) -> list[dict]:
    """A results bag's pairs, checked readable by all three readers and equal in each."""
    pairs = kept_pairs(folder / f"{folder.name}.mcap")  # the repo's reader, in file order
    flat = [pair[key] for pair in pairs for key in OUTPUT_TOPICS]
    by_rosbags = _by_rosbags(folder)
    assert _same(_sorted(by_rosbags), _sorted(flat))
    assert _same(_by_mcap_ros2(folder / f"{folder.name}.mcap"), by_rosbags)
    return pairs


def _replay(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``dragline replay ARGS --quiet`` in this process: exit status, stdout, stderr."""
    capsys.readouterr()
    try:
        status = main([*args, "--quiet"])
    except SystemExit as exit_info:
        status = int(exit_info.code or 0)
    out, err = capsys.readouterr()
    return status, out, err


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_sample_bag(
        tmp_path_factory.mktemp("input") / "bag", RIG, CycleConfig(frames=FRAMES)
    ).path


@pytest.fixture(scope="module")
def full(bag: Path, tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    """The pairs of an uninterrupted replay of ``bag``."""
    out = tmp_path_factory.mktemp("full") / "out"
    assert main([str(bag), "--out", str(out), "--quiet"]) == 0
    pairs = _pairs_in(out)
    assert len(pairs) == FRAMES and sum(len(p["matched"].objects) for p in pairs) > 0
    return pairs


def _copy_with_empty_image(source: Path, target: Path, frame: int) -> None:
    """A copy of ``source`` (a PNG bag) with the left image of pair ``frame`` (0-based)
    emptied."""
    store = interfaces.register()
    with AnyReader([source]) as reader, Writer(
        target, version=9, storage_plugin=StoragePlugin.MCAP
    ) as writer:
        for key, value in bag_custom_data(source).items():  # the rig's baseline
            writer.set_custom_data(key, value)
        out = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=store)
               for c in reader.connections}
        left = 0
        for connection, stamp, raw in reader.messages():
            if connection.topic == "/camera/left/image_raw/compressed":
                if left == frame:
                    msg = reader.deserialize(raw, connection.msgtype)
                    msg.data = msg.data[:0]
                    raw = store.serialize_cdr(msg, connection.msgtype)
                left += 1
            writer.write(out[connection.id], stamp, raw)


def test_an_empty_compressed_image_costs_its_pair_and_nothing_else(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The reported fault: a traceback from cv2.imdecode, a 43-byte unreadable output and every
    pair lost. Now the pair with the empty image is skipped and counted as
    ``undecodable_image`` (as a bad raw frame is), and every other pair equals the intact
    bag's."""
    png = write_sample_bag(tmp_path / "png", RIG, CycleConfig(frames=8), images="png").path
    _copy_with_empty_image(png, tmp_path / "broken", frame=4)
    status, _, err = _replay(capsys, str(png), "--out", str(tmp_path / "good"))
    assert status == 0
    status, out, err = _replay(capsys, str(tmp_path / "broken"), "--out", str(tmp_path / "out"))
    assert status == 0 and "Traceback" not in err, err
    assert "undecodable_image" in out
    good = _pairs_in(tmp_path / "good")
    pairs = _pairs_in(tmp_path / "out")
    assert len(pairs) == 7 and _same(pairs, good[:4] + good[5:])


def _interrupt(bag: Path, out: Path, signum: int) -> tuple[int, str]:
    """Start ``dragline replay``, send ``signum`` by PID once its progress bar shows three
    pairs done; its exit status and stderr."""
    process = subprocess.Popen(
        [str(DRAGLINE), "replay", str(bag), "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )
    assert process.stderr is not None
    chunks: list[bytes] = []
    reader = threading.Thread(target=lambda: chunks.extend(iter(
        lambda: process.stderr.read1(4096), b""
    )), daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        done = re.findall(rb"(\d+)/\d+ \[", b"".join(chunks))
        if done and int(done[-1]) >= 3:
            os.kill(process.pid, signum)
            break
        time.sleep(0.02)
    status = process.wait(timeout=120)
    reader.join(timeout=10)
    return status, b"".join(chunks).decode(errors="replace")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_keeps_a_valid_output_and_resume_finishes_it(
    tmp_path: Path, bag: Path, full: list[dict], capsys: pytest.CaptureFixture[str],
    signum: int,
) -> None:
    out = tmp_path / "out"
    status, err = _interrupt(bag, out, signum)
    name = signal.Signals(signum).name
    assert status == 128 + signum, err[-2000:]
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"dragline replay: error: replay interrupted by {name} after ")
    assert "Traceback" not in err and "rerun with --resume" in line
    kept = _pairs_in(out)
    assert 0 < len(kept) < FRAMES
    last = kept[-1]["left"].header.stamp_ns
    assert f"after {len(kept)} pairs (the last stamped {last} ns)" in line
    assert str(out / "out.mcap") in line
    assert _same(kept, full[: len(kept)])
    status, _, err = _replay(capsys, str(bag), "--out", str(out))
    assert status == 1 and "exists already; rerun with --resume" in err
    status, printed, _ = _replay(capsys, str(bag), "--out", str(out), "--resume")
    assert status == 0 and f"{len(kept)} kept from the earlier run" in printed
    assert _same(_pairs_in(out), full)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no scratch left


def test_random_bytes_input_leaves_no_output_and_a_good_rerun_works(
    tmp_path: Path, bag: Path, full: list[dict], capsys: pytest.CaptureFixture[str]
) -> None:
    noise = tmp_path / "noise.mcap"
    noise.write_bytes(os.urandom(20000))
    out = tmp_path / "new" / "out"
    status, _, err = _replay(capsys, str(noise), "--out", str(out))
    assert status == 1 and len(err.strip().splitlines()) == 1, err
    assert "is not an MCAP file" in err and "no output is left" in err
    assert not (tmp_path / "new").exists()  # its parent was made by the replay too
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    status, _, err = _replay(capsys, str(noise), "--out", str(mine), "--resume")
    assert status == 1 and (mine / "notes.txt").read_text() == "keep me"
    status, _, _ = _replay(capsys, str(bag), "--out", str(out))
    assert status == 0 and _same(_pairs_in(out), full)


def test_sigkill_leaves_nothing_a_resume_would_trust_wrongly(
    tmp_path: Path, bag: Path, full: list[dict], capsys: pytest.CaptureFixture[str]
) -> None:
    """SIGKILL cannot be caught: the output is what the writer had flushed (often an empty
    MCAP, its chunks still in memory). A resume keeps only complete pairs that match the input,
    so it ends with the uninterrupted replay's pairs, never with a gap or a repeat."""
    out = tmp_path / "out"
    status, _ = _interrupt(bag, out, signal.SIGKILL)
    assert status == -signal.SIGKILL
    status, _, err = _replay(capsys, str(bag), "--out", str(out), "--resume")
    assert status == 0, err
    assert _same(_pairs_in(out), full)
