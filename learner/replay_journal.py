"""The replay memory on disk as a journal of chunks, so a resume point costs only what is new.

Each resume point appends one chunk: the transitions added since the previous one, as an
uncompressed ``.npz`` named by their span in the all-time sequence of transitions
(``rows-000000001000-000000002400.npz``). Rebuilding puts every chunk back in order into an
empty memory of the same capacity, each transition in the slot it had
(``ReplayBuffer.restore_rows``), so sampling continues exactly. Chunks whose transitions have
all been overwritten are dropped once a newer resume point no longer names them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from learner.atomic import write_atomically
from learner.checkpoint import CheckpointError
from learner.replay import ReplayBuffer

CHUNK_PATTERN = "rows-*.npz"


class ReplayJournal:
    """Appends the memory's new transitions to ``folder``; rebuilds the memory from it."""

    def __init__(self, folder: Path, replay: ReplayBuffer) -> None:
        self.folder = folder
        self.replay = replay
        self.chunks: list[str] = []
        self._saved_upto = replay.added

    def append(self) -> list[str]:
        """Write the transitions added since the last call; returns the chunks a resume needs."""
        self.folder.mkdir(parents=True, exist_ok=True)
        added = self.replay.added
        fresh = min(added - self._saved_upto, len(self.replay))
        if fresh:
            name = f"rows-{added - fresh:012d}-{added:012d}.npz"
            rows = self.replay.newest(fresh)
            write_atomically(self.folder / name, lambda f: np.savez(f, **rows))
            self.chunks.append(name)
        self._saved_upto = added
        overwritten_before = added - self.replay.capacity
        self.chunks = [name for name in self.chunks if _span(name)[1] > overwritten_before]
        return list(self.chunks)

    def prune(self) -> None:
        """Delete the chunk files no resume point names; call once the new one is written."""
        for path in self.folder.glob(CHUNK_PATTERN):
            if path.name not in self.chunks:
                path.unlink()

    def restore(self, chunks: list[str], added: int) -> None:
        """Rebuild the (empty) memory from ``chunks``, which must end at transition ``added``."""
        for name in chunks:
            first, end = _span(name)
            path = self.folder / name
            try:
                with np.load(path, allow_pickle=False) as data:
                    rows = {field: data[field] for field in data.files}
                self.replay.restore_rows(first, rows)
            except (OSError, ValueError, KeyError) as err:
                raise CheckpointError(f"{path}: replay chunk unreadable or does not fit "
                                      f"({type(err).__name__}: {err})") from None
        if self.replay.added != added:
            raise CheckpointError(f"{self.folder}: the replay chunks end at transition "
                                  f"{self.replay.added}, the resume point at {added}")
        self.chunks = list(chunks)
        self._saved_upto = added


def _span(name: str) -> tuple[int, int]:
    first, end = name.removeprefix("rows-").removesuffix(".npz").split("-")
    return int(first), int(end)
