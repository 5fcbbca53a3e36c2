"""Reading messages from a rosbag2 (MCAP or sqlite3), up to the damage of a damaged one.

:class:`BagReader` opens a rosbag2 folder with ``rosbags.highlevel.AnyReader`` and yields its
messages in log-time order, deserialized with the definitions the bag embeds. A bag that breaks
while it is read (a corrupt chunk, an undecodable message) stops there: the messages before
the damage have been yielded, then :class:`BagError` says where it stopped.

An MCAP file that cannot even be opened (a truncated recording has no summary and no footer)
is read by a sequential scan of its records instead, with the ``mcap`` package's stream
reader, up to the first record that is cut short or unreadable; the bag still counts as
damaged, so the scan ends with a :class:`BagError` too. A bare ``.mcap`` file (no
``metadata.yaml``) is read by that scan in file order.
"""

from __future__ import annotations

import contextlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

from dragline_perception import interfaces
from dragline_perception.bags.errors import BagError

__all__ = ["BASELINE_KEY", "BagMessage", "BagReader", "bag_custom_data"]

#: ``custom_data`` key of a bag's ``metadata.yaml`` holding the rig's baseline, metres.
BASELINE_KEY = "dragline_perception.baseline_m"


@dataclass(frozen=True)
class BagMessage:
    """One deserialized message: topic, type name, log time (nanoseconds), message object."""

    topic: str
    msgtype: str
    log_time_ns: int
    message: Any


def bag_custom_data(path: str | Path) -> dict[str, str]:
    """``custom_data`` of a rosbag2 folder's ``metadata.yaml`` ({} when absent or unreadable)."""
    meta = Path(path) / "metadata.yaml"
    try:
        info = YAML(typ="safe").load(meta.read_text(encoding="utf-8"))
        data = info["rosbag2_bagfile_information"].get("custom_data") or {}
    except (OSError, KeyError, TypeError, AttributeError, ValueError):
        return {}
    return {str(k): str(v) for k, v in data.items()}


class _ExactReader:
    """A binary file whose ``read(n)`` fails when fewer than ``n`` bytes are left."""

    def __init__(self, file: BinaryIO) -> None:
        self.file = file

    def read(self, size: int = -1) -> bytes:
        start = self.file.tell()
        data = self.file.read(size)
        if size > 0 and len(data) < size:
            raise EOFError(
                f"the file ends at byte {start + len(data)}, {size - len(data)} bytes short of "
                "the record being read"
            )
        return data


def _schema_types(schema: Any) -> Any:
    """The rosbags types an MCAP schema record defines (``ros2msg`` or ``ros2idl``)."""
    text = schema.data.decode()
    if schema.encoding == "ros2idl":  # parts "IDL: <name>\n<idl>" split by a line of "="
        types: dict[str, Any] = {}
        for part in text.split("=" * 80 + "\n"):
            body = part.split("\n", 1)[1] if part.startswith("IDL: ") else part
            if body.strip():
                types.update(get_types_from_idl(body))
        return types
    return get_types_from_msg(text, schema.name)


class BagReader:
    """Messages of one bag; use as a context manager.

    Opening raises :class:`BagError` for a path that is not a bag; a bag that is there but
    damaged opens, and :meth:`messages` raises :class:`BagError` where the damage starts.

    Args:
        path: a rosbag2 folder (``metadata.yaml`` and its storage files) or an ``.mcap`` file.

    Attributes:
        topics: topic -> message type of every topic in the bag (known after opening an
            indexed bag; for a scanned file, the topics seen so far).
        counts: topic -> message count from the bag's index, or None for a scanned file.
        open_error: why AnyReader could not open the bag (it is then scanned), or None.
        messages_read: messages yielded so far; ``last_stamp_ns`` the last one's log time.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.topics: dict[str, str] = {}
        self.counts: dict[str, int] | None = None
        self.open_error: str | None = None
        self.messages_read = 0
        self.last_stamp_ns: int | None = None
        self._reader: AnyReader | None = None
        self._scan_files: list[Path] = []
        self._failure: BagError | None = None

    def __enter__(self) -> BagReader:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        if not self.path.exists():
            raise BagError(f"{self.path} does not exist")
        if self.path.is_file() and self.path.suffix == ".mcap":
            self._scan_files = [self.path]
        elif not (self.path / "metadata.yaml").is_file():
            raise BagError(
                f"{self.path} is neither a rosbag2 folder (it has no metadata.yaml) nor an .mcap "
                "file"
            )
        else:
            self._open_folder()

    def _open_folder(self) -> None:
        reader = AnyReader([self.path], default_typestore=interfaces.register())
        try:
            reader.open()
        except Exception as err:  # any reader failure: unreadable
            self.open_error = f"{type(err).__name__}: {err}"
            self._scan_files = sorted(self.path.glob("*.mcap"))
            if not self._scan_files:  # e.g. a damaged sqlite3 file: nothing to recover
                self._failure = self._fail("it does not open", err)
            return
        self._reader = reader
        self.topics = {c.topic: c.msgtype for c in reader.connections}
        self.counts = {}
        for connection in reader.connections:
            self.counts[connection.topic] = (
                self.counts.get(connection.topic, 0) + connection.msgcount
            )

    def close(self) -> None:
        if self._reader is not None:
            with contextlib.suppress(Exception):
                self._reader.close()
            self._reader = None

    def _fail(self, what: str, err: BaseException) -> BagError:
        where = (
            f"after {self.messages_read} messages (last log time {self.last_stamp_ns} ns)"
            if self.messages_read
            else "before its first message"
        )
        return BagError(
            f"{self.path} is damaged {where}: {what}: {type(err).__name__}: {err}",
            messages_read=self.messages_read,
            last_stamp_ns=self.last_stamp_ns,
        )

    def messages(self, topics: Collection[str]) -> Iterator[BagMessage]:
        """Messages on ``topics`` in order; raises :class:`BagError` where the bag breaks."""
        if self._failure is not None:
            raise self._failure
        if self._reader is None and not self._scan_files:
            raise BagError(f"{self.path} is not open")
        if self._reader is not None:
            yield from self._read_indexed(set(topics))
        else:
            yield from self._read_scanned(set(topics))

    def _read_indexed(self, topics: set[str]) -> Iterator[BagMessage]:
        reader = self._reader
        assert reader is not None
        connections = [c for c in reader.connections if c.topic in topics]
        if not connections:
            return
        stream = reader.messages(connections=connections)
        while True:
            try:
                item = next(stream, None)
                if item is None:
                    return
                connection, log_time, raw = item
                message = reader.deserialize(raw, connection.msgtype)
            except Exception as err:  # foreign reader errors, translated
                raise self._fail("reading failed", err) from err
            yield self._count(BagMessage(connection.topic, connection.msgtype, log_time, message))

    def _count(self, message: BagMessage) -> BagMessage:
        self.messages_read += 1
        self.last_stamp_ns = message.log_time_ns
        return message

    def _records(self, file: Path) -> Iterator[Any]:
        from mcap.stream_reader import StreamReader

        with file.open("rb") as handle:
            size = file.stat().st_size
            records = StreamReader(_ExactReader(handle), record_size_limit=size).records
            yield from records

    def _read_scanned(self, topics: set[str]) -> Iterator[BagMessage]:
        from mcap.exceptions import InvalidMagic
        from mcap.records import Channel, Message, Schema

        for file in self._scan_files:
            typestore = get_typestore(Stores.EMPTY)
            schemas: dict[int, Any] = {}
            channels: dict[int, tuple[str, str]] = {}
            records = self._records(file)
            while True:
                try:
                    record = next(records, None)
                    if record is None:
                        break
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                        typestore.register(_schema_types(record))
                        continue
                    if isinstance(record, Channel):
                        schema = schemas.get(record.schema_id)
                        channels[record.id] = (record.topic, schema.name if schema else "")
                        self.topics[record.topic] = channels[record.id][1]
                        continue
                    if not isinstance(record, Message) or record.channel_id not in channels:
                        continue
                    topic, msgtype = channels[record.channel_id]
                    if topic not in topics:
                        continue
                    message = typestore.deserialize_cdr(record.data, msgtype)
                except InvalidMagic as err:
                    raise BagError(
                        f"{self.path} is not an MCAP file: {file.name} does not start with the "
                        "MCAP magic bytes"
                    ) from err
                except Exception as err:  # foreign reader errors, translated
                    what = f"scanning {file.name} failed"
                    if self.open_error is not None:
                        what = f"it does not open ({self.open_error}) and {what}"
                    raise self._fail(what, err) from err
                yield self._count(BagMessage(topic, msgtype, record.log_time, message))
        if self.open_error is not None:
            raise BagError(
                f"{self.path} is damaged: {self.open_error}; {self.messages_read} messages up to "
                f"log time {self.last_stamp_ns} ns were recovered by scanning it",
                messages_read=self.messages_read,
                last_stamp_ns=self.last_stamp_ns,
            )
