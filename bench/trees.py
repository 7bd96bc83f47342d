"""Source trees measured side by side: a commit checked out in a temporary git worktree, and
figures taken in each tree in turn, so that the machine's drift hits them alike."""

from __future__ import annotations

import contextlib
import statistics
import subprocess
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@contextlib.contextmanager
def worktree(rev: str) -> Iterator[Path]:
    """REV checked out in a temporary git worktree, removed afterwards."""
    with tempfile.TemporaryDirectory(prefix="tether-baseline-") as scratch:
        path = Path(scratch) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), rev],
                       check=True, capture_output=True)
        try:
            yield path
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(path)],
                           check=False, capture_output=True)


def medians_in_turns(trees: dict[str, Path], measure: Callable[[Path], dict[str, float]],
                     rounds: int) -> dict[str, dict[str, float]]:
    """For each named tree, the median of each figure ``measure(tree)`` returns, over ``rounds``
    rounds in which the trees take turns."""
    samples: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    for _ in range(rounds):
        for name, tree in trees.items():
            samples[name].append(measure(tree))
    return {name: {key: statistics.median(s[key] for s in runs) for key in runs[0]}
            for name, runs in samples.items()}
