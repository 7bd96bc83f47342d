"""Checkpoints that a crash cannot half-write, and that load without running pickled code.

A checkpoint is one ``torch.save`` of a plain payload, e.g.
``{"algorithm": algo.state_dict(), "config": to_dict(config), "episode": 120}``: tensors,
numbers, strings, lists and dicts only, so ``torch.load(weights_only=True)`` reads it back and
a doctored file cannot execute code. It is written atomically (learner.atomic).

The replay memory is saved apart, as a journal of chunks (learner.replay_journal): it is large,
and a model checkpoint should stay small enough to keep every 10 episodes.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import TYPE_CHECKING, Any

from learner.atomic import write_atomically

if TYPE_CHECKING:
    import torch


ONNX_SUFFIX = ".onnx"
"""A model file with this suffix is an ONNX policy export (learner.onnx_export), not a checkpoint."""


def is_onnx(path: str | Path) -> bool:
    return Path(path).suffix.lower() == ONNX_SUFFIX


class CheckpointError(RuntimeError):
    """A checkpoint that is missing or cannot be read; the message names the file."""


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` to ``path`` atomically. It is serialised in memory first, so a full
    disk surfaces as the file system's own error (learner.atomic.StorageError)."""
    import torch  # here, not at the top: a learner that reads no checkpoint starts without it

    serialised = io.BytesIO()
    torch.save(payload, serialised)
    write_atomically(Path(path), lambda f: f.write(serialised.getbuffer()))


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint written by ``save_checkpoint`` (tensors land on ``map_location``)."""
    import torch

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


def _reason(err: Exception) -> str:
    """The first line of an error, with its type: enough to tell why, without the traceback."""
    lines = str(err).strip().splitlines()
    return f"{type(err).__name__}: {lines[0][:160]}" if lines else type(err).__name__
