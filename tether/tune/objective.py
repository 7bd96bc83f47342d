"""What a trial's runs are worth, read from their run directories: the objective and what the
pruner sees at each checkpoint. Pure functions of the files `tether run` writes, so that a
finished run is judged the same on any machine, under any load.

The objective counts the training a run needed to reach its validation target (the early stop,
learner.early_stop): the world ticks (or episodes) of its episode records up to the stopping
checkpoint. A run that misses the target within its budget counts the whole budget times
(1 + penalty x shortfall), where the shortfall is how far below the target its best validation
stayed, as a share of the target: always worse than any run that reached it, and better the
closer it came.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from learner.records import read_events, read_records
from tether.tune.space import Objective


@dataclass(frozen=True)
class RunOutcome:
    """How one training run of a trial went."""

    reached: bool
    """A checkpoint validated at the target (the run stopped early)."""
    episodes: int
    """Training episodes up to the stopping checkpoint; all of them if it missed."""
    ticks: int
    """World ticks of those episodes."""
    best_validation: float | None
    """Best validation success rate of the run's checkpoints; None if none was validated."""
    value: float
    """What the run adds to the trial's value (less is better)."""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def shortfall(success_rate: float | None, target: float) -> float:
    """How far a validation stayed below the target, as a share of it: 0 at or above the
    target, 1 for no success (or no validation) at all."""
    if target <= 0:
        return 0.0
    return max(0.0, target - (success_rate or 0.0)) / target


def run_outcome(run_dir: Path, target: float, objective: Objective, budget_episodes: int,
                max_ticks: int) -> RunOutcome:
    """The outcome of the finished run in ``run_dir``, trained for at most ``budget_episodes``
    episodes of at most ``max_ticks`` ticks towards validation success ``target``."""
    events = read_events(run_dir)
    records = read_records(run_dir)
    stop = next((e for e in events if e["event"] == "stopped_early"), None)
    kept = records if stop is None else records[:stop["episodes"]]
    ticks = sum(r["ticks"] for r in kept)
    best = max((e["success_rate"] for e in events if e["event"] == "validated"), default=None)
    measured = ticks if objective.measure == "env_ticks" else len(kept)
    if stop is not None:
        value = float(measured)
    else:
        whole = budget_episodes * (max_ticks if objective.measure == "env_ticks" else 1)
        value = whole * (1.0 + objective.penalty * shortfall(best, target))
    return RunOutcome(reached=stop is not None, episodes=len(kept), ticks=ticks,
                      best_validation=best, value=value)


def checkpoint_shortfalls(events: list[dict[str, Any]], target: float,
                          finished: bool) -> list[tuple[int, float]]:
    """Per checkpoint of a run so far, its episodes and the run's shortfall there: its own
    validation's, or for a checkpoint not validated (too few training successes) the latest
    one before it (1 before any). While the run goes on, the newest checkpoint waits until its
    validation, or the next event, says which it was."""
    found: list[tuple[int, float]] = []
    latest, pending = 1.0, None
    for event in events:
        if event["event"] == "checkpoint":
            if pending is not None:
                found.append((pending, latest))
            pending = event["episodes"]
        elif event["event"] == "validated":
            latest = shortfall(event["success_rate"], target)
            if pending == event["episodes"]:
                found.append((pending, latest))
                pending = None
    if finished and pending is not None:
        found.append((pending, latest))
    return found


def trial_shortfall(done: list[float], current: float, runs: int) -> float:
    """What the pruner sees: the mean shortfall over a trial's ``runs`` runs, the finished ones
    at their best validation's (0 if they reached the target), the current one at ``current``,
    those not started yet at 1. It falls as the trial trains, and trials are compared at the
    same run and checkpoint (the step)."""
    return (sum(done) + current + (runs - len(done) - 1)) / runs
