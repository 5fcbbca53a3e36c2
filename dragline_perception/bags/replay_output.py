"""The output side of a replay: the results bag's topics, writing one pair's three messages at
a time, reading the complete pairs back (for ``--resume``), and swapping a rebuilt bag into
place so the output folder always holds a complete MCAP."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Writer

from dragline_perception.bags import convert
from dragline_perception.bags.errors import BagError
from dragline_perception.bags.reading import BagReader
from dragline_perception.results import DetectionArray, MatchedObjectArray
from dragline_sim.files import fsync_folder

__all__ = [
    "OUTPUT_TOPICS",
    "PairRecords",
    "ResultsOutput",
    "first_missing",
    "kept_pairs",
    "swap_in",
]

OUTPUT_TOPICS = {
    "left": ("/dragline/left/detections", "dragline_perception/msg/DetectionArray"),
    "matched": ("/dragline/matched_objects", "dragline_perception/msg/MatchedObjectArray"),
    "right": ("/dragline/right/detections", "dragline_perception/msg/DetectionArray"),
}

#: One pair's results by key of :data:`OUTPUT_TOPICS`: ``left`` and ``right``
#: :class:`DetectionArray`, ``matched`` :class:`MatchedObjectArray`.
PairRecords = dict[str, DetectionArray | MatchedObjectArray]


class ResultsOutput:
    """The results bag being written: one pair's three messages at a time."""

    def __init__(self, writer: Writer, typestore: Any) -> None:
        self.writer = writer
        self.typestore = typestore
        self.connections = {
            key: writer.add_connection(topic, msgtype, typestore=typestore)
            for key, (topic, msgtype) in OUTPUT_TOPICS.items()
        }

    def write(self, records: PairRecords) -> None:
        for key, connection in self.connections.items():
            array = records[key]
            msg = (
                convert.matched_array_message(self.typestore, array)
                if isinstance(array, MatchedObjectArray)
                else convert.detection_array_message(self.typestore, array)
            )
            data = self.typestore.serialize_cdr(msg, connection.msgtype)
            self.writer.write(connection, array.header.stamp_ns, data)


def kept_pairs(output_mcap: Path) -> list[PairRecords]:
    """The complete pairs of a results MCAP, in the order written: each pair's ``left``,
    ``matched`` and ``right`` results. Read in file order with :class:`BagReader`, so a file
    cut short (a killed replay) gives the complete pairs before the cut; a pair missing one of
    its messages, and everything after it, is left out."""
    by_topic = {topic: key for key, (topic, _) in OUTPUT_TOPICS.items()}
    records: list[tuple[str, DetectionArray | MatchedObjectArray]] = []
    with BagReader(output_mcap) as reader:
        try:
            for message in reader.messages(list(by_topic)):
                key = by_topic[message.topic]
                read = (
                    convert.matched_array_from_message if key == "matched"
                    else convert.detection_array_from_message
                )
                records.append((key, read(message.message)))
        except BagError:
            pass  # the messages before the damage are what a killed replay kept
    pairs = []
    for start in range(0, len(records) - 2, 3):
        triple = records[start : start + 3]
        if [key for key, _ in triple] != list(OUTPUT_TOPICS):
            break
        pair = dict(triple)
        if pair["left"].header.stamp_ns != pair["matched"].header.stamp_ns:
            break
        pairs.append(pair)
    return pairs


def first_missing(folder: Path) -> Path:
    """The outermost folder of ``folder``'s path that does not exist yet (what writing creates)."""
    missing = folder
    while not missing.parent.exists():
        missing = missing.parent
    return missing


def swap_in(new: Path, folder: Path) -> None:
    """Put a closed rosbag2 folder's files over ``folder``'s, the MCAP first: each rename is
    atomic, so ``folder`` always holds a complete MCAP."""
    for name in (f"{folder.name}.mcap", "metadata.yaml"):
        os.replace(new / name, folder / name)
    fsync_folder(folder)
