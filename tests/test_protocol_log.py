"""Message log tests: round trip, a file cut short by a crash, a file that is not a log."""

from __future__ import annotations

from pathlib import Path

import pytest

from protocol import PROTOCOL_VERSION, LogRecord, MessageLogReader, MessageLogWriter
from protocol.log import MAGIC, MessageLogError

CONFIG = {"algorithm": "dqn", "robots": 4, "lr": 1e-4, "scenario": {"name": "gate"}}
RECORDS = [
    LogRecord("in", b"\x00k\x8bEg", 1.5, b"\x85\xa1v\x01"),
    LogRecord("out", b"\x00k\x8bEg", 1.75, b""),
    LogRecord("in", "sim-3", 2.0, bytes(range(256)) * 40),
]


def write_log(path: Path, records: list[LogRecord] = RECORDS, **kwargs: int) -> None:
    with MessageLogWriter(path, {"config": CONFIG}, **kwargs) as log:
        for r in records:
            log.write(r.direction, r.peer, r.data, when=r.time)


def read_log(path: Path) -> tuple[dict, list[LogRecord]]:
    with MessageLogReader(path) as log:
        return log.header, list(log)


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "messages.log"
    write_log(path)
    header, records = read_log(path)
    assert header["protocol_version"] == PROTOCOL_VERSION
    assert header["config"] == CONFIG
    assert isinstance(header["created"], float)
    assert records == RECORDS


def test_write_stamps_the_time_when_none_is_given(tmp_path: Path) -> None:
    path = tmp_path / "messages.log"
    with MessageLogWriter(path, {}) as log:
        log.write("out", b"id", b"frame")
    (record,) = read_log(path)[1]
    assert record.time >= read_log(path)[0]["created"]


@pytest.mark.parametrize("cut", [1, 100, len(RECORDS[-1].data) + 10])
def test_cut_short_file_reads_up_to_the_last_whole_record(tmp_path: Path, cut: int) -> None:
    path = tmp_path / "messages.log"
    write_log(path)
    path.write_bytes(path.read_bytes()[:-cut])
    assert read_log(path)[1] == RECORDS[:-1]


def test_records_reach_the_file_every_flush_every_records(tmp_path: Path) -> None:
    path = tmp_path / "messages.log"
    log = MessageLogWriter(path, {}, flush_every=2)
    for r in RECORDS[:2]:
        log.write(r.direction, r.peer, r.data, when=r.time)
    assert read_log(path)[1] == RECORDS[:2]  # as a crash right now would leave it
    log.close()


def test_wrong_magic_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "not-a-log.bin"
    path.write_bytes(b"PK\x03\x04" + bytes(100))
    with pytest.raises(MessageLogError, match="not a tether message log"):
        MessageLogReader(path)


def test_cut_short_header_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "messages.log"
    write_log(path, [])
    path.write_bytes(path.read_bytes()[: len(MAGIC) + 3])
    with pytest.raises(MessageLogError, match="header"):
        MessageLogReader(path)


def test_an_existing_log_is_never_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "messages.log"
    write_log(path)
    with pytest.raises(FileExistsError):
        MessageLogWriter(path, {})
    assert read_log(path)[1] == RECORDS


def test_bad_direction_is_refused(tmp_path: Path) -> None:
    with MessageLogWriter(tmp_path / "messages.log", {}) as log, pytest.raises(ValueError):
        log.write("sideways", b"id", b"frame")
