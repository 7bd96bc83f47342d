"""Files that a crash cannot half-write, and a clear error when the disk refuses one.

Every write goes to a temporary file in the same folder, is fsynced, then renamed over the old
file (``os.replace`` is atomic on POSIX), so a reader sees the old file or the new one, never a
torn one: a SIGKILL in the middle leaves at most a stray ``.NAME.*.tmp`` beside it.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

_UMASK = os.umask(0)
os.umask(_UMASK)


class StorageError(RuntimeError):
    """A run file could not be written (disk full, read-only or missing folder, permissions);
    the message names the file and the system's reason. The previous version is intact."""


def write_atomically(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Run ``write`` on a temporary file beside ``path``, fsync it, then rename it over ``path``.
    On any failure the temporary file is removed and an existing ``path`` is left untouched."""
    try:
        fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        raise StorageError(f"cannot write {path}: {err.strerror or err}") from None
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # as open() would make it; mkstemp makes it private
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
        _fsync_folder(path.parent)  # make the rename itself durable
    except OSError as err:
        Path(tmp_name).unlink(missing_ok=True)
        raise StorageError(f"cannot write {path}: {err.strerror or err}") from None
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise


def write_text_atomically(path: Path, text: str) -> None:
    write_atomically(path, lambda f: f.write(text.encode()))


def remove_stray_temporaries(folder: Path) -> None:
    """Delete what writes cut short by a SIGKILL left behind (never a finished file)."""
    for stray in folder.glob(".*.tmp"):
        stray.unlink(missing_ok=True)


def _fsync_folder(folder: Path) -> None:
    directory = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)
