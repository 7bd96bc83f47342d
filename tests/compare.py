"""Exact comparison of checkpoint payloads: nested dicts, lists, tensors, arrays and scalars."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from learner.checkpoint import load_checkpoint
from learner.records import read_records


def assert_identical(a: Any, b: Any, where: str = "") -> None:
    """Fail with the first key path at which ``a`` and ``b`` differ, bit for bit."""
    assert type(a) is type(b), f"{where or 'value'}: {type(a).__name__} vs {type(b).__name__}"
    if isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys {sorted(a.keys() ^ b.keys(), key=str)} differ"
        for key in a:
            assert_identical(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), f"{where}: length {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_identical(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor | np.ndarray):
        same = torch.equal(a, b) if isinstance(a, torch.Tensor) else np.array_equal(a, b)
        assert a.dtype == b.dtype and a.shape == b.shape and same, (
            f"{where}: {a.dtype} {tuple(a.shape)} vs {b.dtype} {tuple(b.shape)}, or values differ")
    else:
        assert a == b, f"{where}: {a!r} vs {b!r}"


RUN_SPECIFIC = ("stats", "provenance")
"""Checkpoint keys that say how a run went, not what it learned: the server's message counts
(a resume says Hello again, fuzzing adds messages) and provenance (a commit may land between
two runs compared)."""


def assert_same_checkpoint(a_path: Path, b_path: Path) -> None:
    """Two checkpoint files hold the same training state, bit for bit."""
    a, b = load_checkpoint(a_path), load_checkpoint(b_path)
    for key in RUN_SPECIFIC:
        a.pop(key, None), b.pop(key, None)
    assert_identical(a, b, where=a_path.name)


def assert_same_training(straight: Path, other: Path, episodes: int) -> None:
    """Two runs of ``episodes`` episodes hold the same checkpoints, replay chunks and records
    (but their wall times), bit for bit, and learnt something that could have been spoilt."""
    names = sorted(path.name for path in (straight / "checkpoints").glob("*.pt"))
    assert names and names == sorted(path.name for path in (other / "checkpoints").glob("*.pt"))
    for name in names:
        assert_same_checkpoint(straight / "checkpoints" / name, other / "checkpoints" / name)
    chunks = straight / "checkpoints" / "replay"
    for chunk in chunks.iterdir() if chunks.is_dir() else ():
        assert chunk.read_bytes() == (other / "checkpoints" / "replay" / chunk.name).read_bytes()
    records = [[{k: v for k, v in r.items() if k != "wall_s"} for r in read_records(run)]
               for run in (straight, other)]
    assert records[0] == records[1] and len(records[0]) == episodes
    assert records[0][-1]["learn_steps"] > 0
