"""Per-episode records, written as JSONL and CSV in the run directory as episodes finish.

Each line is flushed when written, so a crash loses no finished episode.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class EpisodeRecord:
    """What one finished episode was and how it went."""

    episode: int
    """Episode number in the order the director handed them out."""
    seed: int
    scenario: str
    robots: int
    obstacles: int
    gate_opening_m: float
    """The built-ins' parameters (protocol.scenarios.flat_values); a plug-in's are in the run's
    config, the same for every episode."""
    failure_max_fraction: float
    sim: str
    """Name of the simulator process that ran it."""
    env: int
    ticks: int
    success: bool
    return_mean: float
    """Sum of per-tick rewards, averaged over the episode's robots."""
    wall_s: float
    """Wall-clock seconds from reset to end."""


class RecordWriter:
    """Appends records to ``episodes.jsonl`` and ``episodes.csv``."""

    def __init__(self, run_dir: Path, extra_fields: tuple[str, ...] = ()) -> None:
        self._jsonl = (run_dir / "episodes.jsonl").open("a", encoding="utf-8")
        self._csv_file = (run_dir / "episodes.csv").open("a", encoding="utf-8", newline="")
        names = [f.name for f in fields(EpisodeRecord)] + list(extra_fields)
        self._csv = csv.DictWriter(self._csv_file, fieldnames=names)
        if self._csv_file.tell() == 0:
            self._csv.writeheader()

    def write(self, record: EpisodeRecord, extra: dict[str, Any] | None = None) -> None:
        row = asdict(record) | (extra or {})
        self._jsonl.write(json.dumps(row) + "\n")
        self._jsonl.flush()
        self._csv.writerow(row)
        self._csv_file.flush()

    def close(self) -> None:
        self._jsonl.close()
        self._csv_file.close()


class EventWriter:
    """Appends what happened to the run's simulators to ``events.jsonl``, one JSON per line:
    joins, departures, silent simulators dropped, episodes aborted, resumes."""

    def __init__(self, run_dir: Path) -> None:
        self._file = (run_dir / "events.jsonl").open("a", encoding="utf-8")

    def write(self, event: str, **details: Any) -> None:
        self._file.write(json.dumps({"time": round(time.time(), 3), "event": event} | details) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_records(run_dir: Path) -> list[dict[str, Any]]:
    """All records of a run directory, in the order they finished."""
    path = Path(run_dir) / "episodes.jsonl"
    with path.open(encoding="utf-8") as lines:
        return [json.loads(line) for line in lines if line.strip()]


def read_events(run_dir: Path) -> list[dict[str, Any]]:
    """The run's events (``EventWriter``) in the order they happened; none before the first."""
    path = Path(run_dir) / "events.jsonl"
    if not path.exists():
        return []
    with path.open(encoding="utf-8") as lines:
        return [json.loads(line) for line in lines if line.strip()]


def summarize(records: list[dict[str, Any]]) -> dict[str, Any]:
    """The JSON summary `tether eval` prints."""
    episodes = len(records)
    successes = sum(1 for r in records if r["success"])
    ticks = [r["ticks"] for r in records]
    return {
        "episodes": episodes,
        "successes": successes,
        "success_rate": successes / episodes if episodes else 0.0,
        "mean_ticks": sum(ticks) / episodes if episodes else 0.0,
        "mean_return": sum(r["return_mean"] for r in records) / episodes if episodes else 0.0,
    }
