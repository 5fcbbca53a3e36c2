"""The input side of a replay: stop signals taken at safe points, and the bag's messages as
the pairing sees them (compressed images decoded by the node's decoder)."""

from __future__ import annotations

import signal
import threading
from collections.abc import Collection, Iterator
from typing import Any

from dragline_perception.bags.frames import BagTopics
from dragline_perception.bags.reading import BagMessage, BagReader
from dragline_perception.images import COMPRESSED_TYPE, IMAGE_TYPE, ImageError, decode_image

__all__ = ["DecodingReader", "Signalled", "StopSignals"]


class StopSignals:
    """SIGINT and SIGTERM become a request to stop at the next safe point (before the next input
    message is taken, never inside a write); a second signal stops at once. Handlers are only
    installed from the main thread, and the previous ones are put back on exit."""

    def __init__(self) -> None:
        self.received: tuple[str, int] | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, signal.SIG_DFL if previous is None else previous)

    def _handle(self, signum: int, frame: object) -> None:
        if self.received is not None:
            raise KeyboardInterrupt
        self.received = (signal.Signals(signum).name, signum)


class Signalled(Exception):
    """Raised at a safe point after a stop signal."""


class DecodingReader:
    """The input reader as :class:`StereoPairs` sees it: stops at a stop signal, and decodes
    each camera's compressed images as they are read, with the node's decoder; the pairing then
    gets its pixels as an ``rgb8`` Image. One that is empty or undecodable is passed on
    unchanged and the pairing skips and counts it (``undecodable_image``), as it does a bad raw
    image. A camera's images are those of the first of its topics seen, as there."""

    def __init__(
        self, reader: BagReader, topics: BagTopics, typestore: Any, signals: StopSignals
    ) -> None:
        self.reader = reader
        self.counts = reader.counts
        self._typestore = typestore
        self._signals = signals
        self._camera = {
            topic: side
            for side in ("left", "right")
            for topic in (topics.image(side), topics.image(side) + "/compressed")
        }
        self._chosen: dict[str, str] = {}

    def messages(self, topics: Collection[str]) -> Iterator[BagMessage]:
        for message in self.reader.messages(topics):
            if self._signals.received is not None:
                raise Signalled
            side = self._camera.get(message.topic)
            if side is not None and message.msgtype == COMPRESSED_TYPE:
                if self._chosen.setdefault(side, message.topic) == message.topic:
                    message = self._decoded(message)
            elif side is not None and message.msgtype == IMAGE_TYPE:
                self._chosen.setdefault(side, message.topic)
            yield message

    def _decoded(self, message: BagMessage) -> BagMessage:
        msg = message.message
        try:
            rgb = decode_image(msg, compressed=True)
        except ImageError:
            # one damaged frame in a recording the user cannot fix: passed on as it is, so the
            # pairing refuses it as ``undecodable_image``, skips its pair and counts it (a stop
            # here would stop every resume at the same frame)
            return message
        height, width = rgb.shape[:2]
        image = self._typestore.types[IMAGE_TYPE](
            header=msg.header, height=height, width=width, encoding="rgb8", is_bigendian=0,
            step=3 * width, data=rgb.reshape(-1),
        )
        return BagMessage(message.topic, IMAGE_TYPE, message.log_time_ns, image)
