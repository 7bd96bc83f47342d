"""A log of every frame a process sent or received, byte for byte, for replay and debugging.

File layout: ``MAGIC``, then a msgpack stream: one header map, then one record per message,
``[direction, peer, time, data]``. Records are only ever appended, so a process killed
mid-write leaves a file whose last record is cut short; the reader stops cleanly before it.
The frames are kept exactly as they crossed the wire (not re-encoded), so a replay sees what
the peer saw, including frames that ``decode`` refused. See docs/protocol.md.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Mapping
from typing import Any, NamedTuple

import msgpack

from protocol.messages import PROTOCOL_VERSION

MAGIC = b"TETHER-MSGLOG/1\n"
"""First bytes of every log; the digit is the log format version (not the protocol's)."""
DIRECTIONS = ("in", "out")


class LogRecord(NamedTuple):
    """One frame as it crossed the wire."""

    direction: str
    """"in" (received) or "out" (sent), from the logging process's side."""
    peer: bytes | str
    """Who the frame came from or went to, e.g. a simulator's ZeroMQ identity."""
    time: float
    """Wall-clock time of the send or receive, seconds since the epoch."""
    data: bytes
    """The frame, byte for byte."""


class MessageLogError(ValueError):
    """A file that is not a readable message log."""


class MessageLogWriter:
    """Appends records to a new log file; one writer per file, used from one thread.

    The header is ``{"protocol_version", "created", "config"}`` updated with ``header`` (plain
    data: the run's resolved config under ``"config"``). Records are buffered and flushed every
    ``flush_every`` records, so a crashed process loses at most the last ``flush_every - 1``;
    the file is opened exclusively, so an existing log is never overwritten.
    """

    def __init__(
        self, path: str | os.PathLike[str], header: Mapping[str, Any], *, flush_every: int = 8
    ) -> None:
        if flush_every < 1:
            raise ValueError(f"flush_every must be at least 1, got {flush_every}")
        self._packer = msgpack.Packer()
        full = {"protocol_version": PROTOCOL_VERSION, "created": time.time(), "config": {}}
        head = MAGIC + self._packer.pack({**full, **header})  # refuses non-plain data early
        self._file = open(path, "xb")  # noqa: SIM115 -- the writer owns it until close()
        self._file.write(head)
        self._file.flush()
        self._flush_every = flush_every
        self._unflushed = 0

    def write(
        self, direction: str, peer: bytes | str, data: bytes, when: float | None = None
    ) -> None:
        """Append one frame; ``when`` defaults to now (``time.time()``)."""
        if direction not in DIRECTIONS:
            raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
        if type(peer) not in (bytes, str) or not isinstance(data, bytes | bytearray | memoryview):
            kinds = f"{type(peer).__name__}, {type(data).__name__}"
            raise TypeError(f"peer must be bytes or str and data bytes-like, got {kinds}")
        record = [direction, peer, time.time() if when is None else float(when), data]
        self._file.write(self._packer.pack(record))
        self._unflushed += 1
        if self._unflushed >= self._flush_every:
            self.flush()

    def flush(self) -> None:
        """Hand buffered records to the operating system (survives a process crash)."""
        self._file.flush()
        self._unflushed = 0

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> MessageLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MessageLogReader:
    """Reads a log once, front to back: ``.header``, then iterate for ``LogRecord``s."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self._path = os.fspath(path)
        self._file = open(path, "rb")  # noqa: SIM115 -- the reader owns it until close()
        try:
            self.header = self._read_header()
        except BaseException:
            self._file.close()
            raise

    def _read_header(self) -> dict[str, Any]:
        magic = self._file.read(len(MAGIC))
        if magic != MAGIC:
            raise MessageLogError(
                f"{self._path}: not a tether message log (starts {magic!r}, expected {MAGIC!r})"
            )
        self._unpacker = msgpack.Unpacker(self._file, raw=False)
        try:
            header = self._unpacker.unpack()
        except (msgpack.OutOfData, ValueError):
            raise MessageLogError(f"{self._path}: the header is cut short or corrupt") from None
        if type(header) is not dict or "protocol_version" not in header:
            raise MessageLogError(f"{self._path}: the header is not a map with protocol_version")
        return header

    def __iter__(self) -> Iterator[LogRecord]:
        for index, obj in enumerate(self._objects()):
            yield self._record(obj, index)

    def _objects(self) -> Iterator[Any]:
        """The stream's complete objects; a cut-short last one ends the stream silently."""
        try:
            yield from self._unpacker
        except ValueError as err:
            raise MessageLogError(f"{self._path}: corrupt record ({err!r})") from None

    def _record(self, obj: Any, index: int) -> LogRecord:
        if not (
            type(obj) is list
            and len(obj) == len(LogRecord._fields)
            and obj[0] in DIRECTIONS
            and type(obj[1]) in (bytes, str)
            and type(obj[2]) is float
            and type(obj[3]) is bytes
        ):
            raise MessageLogError(
                f"{self._path}: record {index} is not [direction, peer, time, data]"
            )
        return LogRecord(*obj)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> MessageLogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
