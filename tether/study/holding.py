"""Whether a cell kept what it learned: once one of its checkpoints validated at the target,
how many of the later checkpoints that selection validated stayed there.

A run that learns and then forgets can still be selected well (its best checkpoint is early),
so the selected checkpoint's validation alone hides it; the later checkpoints show it. Read from
the selection's validations (`selection.json`'s ``tried``: every ``selection.every``-th
checkpoint), which results.json keeps per cell as ``training.validations``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

TARGET = 0.9
"""The validation success rate a checkpoint holds at."""
HOLDS = 0.9
"""The share of the later checkpoints that must hold for the cell to hold."""


@dataclass(frozen=True)
class Held:
    first: str
    """The first checkpoint that validated at ``TARGET``."""
    kept: int
    """Later validated checkpoints that stayed at ``TARGET``."""
    later: int
    """Later validated checkpoints."""

    @property
    def holds(self) -> bool:
        return self.kept >= HOLDS * self.later


def validations(tried: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The selection's validations as results.json keeps them, in checkpoint order."""
    return sorted(({key: t[key] for key in ("checkpoint", "successes", "episodes")} for t in tried),
                  key=lambda v: v["checkpoint"])


def held(training: dict[str, Any] | None) -> Held | None:
    """How the cell's checkpoints after its first at ``TARGET`` fared; None when it has no
    validations recorded or none reached ``TARGET``."""
    tried = (training or {}).get("validations") or []
    reached = [v["successes"] >= TARGET * v["episodes"] for v in tried]
    if True not in reached:
        return None
    first = reached.index(True)
    return Held(tried[first]["checkpoint"], sum(reached[first + 1:]), len(reached) - first - 1)


def words(h: Held | None) -> str:
    """The Cells table's entry."""
    if h is None:
        return ""
    return f"from {h.first}: {h.kept} of {h.later}" if h.later else f"from {h.first}: none later"
