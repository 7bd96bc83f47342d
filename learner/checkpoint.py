"""Checkpoints that a crash cannot half-write, and that load without running pickled code.

A checkpoint is one ``torch.save`` of a plain payload, e.g.
``{"algorithm": algo.state_dict(), "config": to_dict(config), "episode": 120}``: tensors,
numbers, strings, lists and dicts only, so ``torch.load(weights_only=True)`` reads it back and
a doctored file cannot execute code. Every write goes to a temporary file in the same folder,
is fsynced, then renamed over the old file (``os.replace`` is atomic on POSIX), so a reader sees
the old checkpoint or the new one, never a torn one.

The replay memory is saved apart, as a numpy ``.npz`` of its ``state_dict`` (it is large, and a
model checkpoint should stay small enough to keep every 10 episodes).
"""

from __future__ import annotations

import os
import pickle
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
import torch

from learner.replay import ReplayBuffer


class CheckpointError(RuntimeError):
    """A checkpoint that is missing or cannot be read; the message names the file."""


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``path`` atomically."""
    _atomic_write(Path(path), lambda f: torch.save(payload, f))


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint written by ``save_checkpoint`` (tensors land on ``map_location``)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint file there")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError:  # torch's own text here advises weights_only=False: no
        raise CheckpointError(f"{path}: not a readable checkpoint (not a torch file, or it holds "
                              "objects other than tensors and plain data)") from None
    except Exception as err:  # a torn file fails deep in the unzipper or unpickler, any way
        raise CheckpointError(f"{path}: not a readable checkpoint ({_reason(err)})") from None
    if not isinstance(payload, dict):
        raise CheckpointError(f"{path}: expected a dict payload, got {type(payload).__name__}")
    return payload


def save_replay(path: str | Path, replay: ReplayBuffer) -> None:
    """Write the replay memory's filled part to ``path`` (.npz, uncompressed) atomically."""
    arrays = {name: np.asarray(value) for name, value in replay.state_dict().items()}
    _atomic_write(Path(path), lambda f: np.savez(f, **arrays))


def load_replay(path: str | Path, replay: ReplayBuffer) -> None:
    """Fill ``replay`` (same capacity and shapes) from a ``save_replay`` file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no replay file there")
    try:
        with np.load(path, allow_pickle=False) as data:
            state = {name: data[name] for name in data.files}
    except Exception as err:  # as in load_checkpoint: a torn zip can fail in many ways
        raise CheckpointError(f"{path}: not a readable replay file ({_reason(err)})") from None
    try:
        replay.load_state_dict(state)
    except (KeyError, ValueError) as err:
        raise CheckpointError(f"{path}: does not fit this replay memory ({_reason(err)})") \
            from None


def _atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Run ``write`` on a temporary file beside ``path``, fsync it, then rename it over ``path``.
    On any failure the temporary file is removed and an existing ``path`` is left untouched."""
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    directory = os.open(path.parent, os.O_RDONLY)
    try:  # make the rename itself durable
        os.fsync(directory)
    finally:
        os.close(directory)


def _reason(err: Exception) -> str:
    """The first line of an error, with its type: enough to tell why, without the traceback."""
    lines = str(err).strip().splitlines()
    return f"{type(err).__name__}: {lines[0][:160]}" if lines else type(err).__name__
