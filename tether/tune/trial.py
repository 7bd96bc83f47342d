"""One trial: a real `tether run` per condition and seed, followed while it trains.

Each run is a child process group of its own (``start_new_session``) that ends with the
searcher (tether.lifetime). While it runs, its ``events.jsonl`` is read every ``POLL_S``: each
checkpoint's validation goes to Optuna's pruner (``trial.report`` at step ``run index x
budget.episodes + episodes``), and a trial the pruner stops has its run's group stopped as on
Ctrl-C before ``optuna.TrialPruned`` is raised. The trial's value, its wall time and every
run's outcome are kept in the trial's user attrs.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import optuna

from learner.config import load_config
from learner.records import read_events
from tether.lifetime import ending_with_this_process, stop_process_group
from tether.tune.objective import checkpoint_shortfalls, run_outcome, shortfall, trial_shortfall
from tether.tune.space import Run, Space, run_overrides, run_values, runs, suggest

TRIALS_DIR = "trials"
POLL_S = 0.5
STOP_WAIT_S = 15.0


class RunFailed(RuntimeError):
    """A training run of a trial failed: the trial fails, the search goes on."""


def trial_dir(out: Path, number: int) -> Path:
    return out / TRIALS_DIR / f"{number:04d}"


def train_trial(trial: optuna.Trial, space: Space, out: Path, base: Path) -> float:
    """Draw ``trial``'s params, train every run of it from config ``base``, and return its
    value: the sum of its runs' (tether.tune.objective)."""
    values = run_values(space, suggest(trial, space))
    plan = runs(space)
    done: list[float] = []
    outcomes: dict[str, Any] = {}
    for index, run in enumerate(plan):
        overrides = run_overrides(space, values, run)
        config = load_config(base, overrides)
        target = config.training.stop_when.validation_success
        every = config.training.checkpoint_every_episodes
        offset = index * space.budget.episodes

        def report(episodes: int, current: float, offset: int = offset, run: Run = run) -> None:
            trial.report(trial_shortfall(done, current, len(plan)), offset + episodes)
            if trial.should_prune():
                raise optuna.TrialPruned(f"validation lags at {run.name}, episode {episodes}")

        run_dir = trial_dir(out, trial.number) / run.name
        started = time.monotonic()
        _train(run_dir, base, overrides, _Reports(target, report))
        outcome = run_outcome(run_dir, target, space.objective, space.budget.episodes,
                              config.world.max_ticks)
        done.append(0.0 if outcome.reached else shortfall(outcome.best_validation, target))
        if outcome.reached:  # it stays at its target: its later checkpoints count as met
            for episodes in range(outcome.episodes + every, space.budget.episodes + 1, every):
                report(episodes, 0.0)
        outcomes[run.name] = outcome.as_dict() | {"wall_s": round(time.monotonic() - started, 1)}
        trial.set_user_attr("runs", outcomes)
        print(f"tune: trial {trial.number} {run.name}: "
              f"{'reached' if outcome.reached else 'missed'} the target after {outcome.episodes} "
              f"episodes, {outcome.ticks} ticks", flush=True)
    trial.set_user_attr("wall_s", round(sum(o["wall_s"] for o in outcomes.values()), 1))
    trial.set_user_attr("episodes", sum(o["episodes"] for o in outcomes.values()))
    trial.set_user_attr("ticks", sum(o["ticks"] for o in outcomes.values()))
    return sum(o["value"] for o in outcomes.values())


class _Reports:
    """Hands each checkpoint of a run to ``report`` once, as the run's events say it is known."""

    def __init__(self, target: float, report: Callable[[int, float], None]) -> None:
        self.target, self.report, self.sent = target, report, 0

    def __call__(self, events: list[dict[str, Any]], finished: bool) -> None:
        found = checkpoint_shortfalls(events, self.target, finished)
        for episodes, missing in found[self.sent:]:
            self.sent += 1
            self.report(episodes, missing)


def _train(run_dir: Path, base: Path, overrides: dict[str, Any],
           follow: Callable[[list[dict[str, Any]], bool], None]) -> None:
    """Run `tether run` into ``run_dir``, handing its events to ``follow`` as they come; the
    run's group is stopped if anything (the pruner, Ctrl-C) ends the wait early."""
    run_dir.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, "-m", "tether", "run", "--config", str(base), "--run-dir", str(run_dir)]
    for key, value in overrides.items():
        argv += ["--set", f"{key}={json.dumps(value)}"]
    log = run_dir.with_suffix(".log")
    with open(log, "a", encoding="utf-8") as sink:
        child = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=sink, stderr=subprocess.STDOUT,
                                 start_new_session=True, preexec_fn=ending_with_this_process())
        try:
            while child.poll() is None:
                follow(_events_so_far(run_dir), False)
                time.sleep(POLL_S)
        finally:
            if child.poll() is None:
                stop_process_group(child, STOP_WAIT_S)
    if child.returncode != 0:
        raise RunFailed(f"{run_dir.name}: tether run exited with status {child.returncode} (log: {log})")
    follow(read_events(run_dir), True)


def _events_so_far(run_dir: Path) -> list[dict[str, Any]]:
    """The events a running run has written; none while its newest line is half written."""
    try:
        return read_events(run_dir)
    except ValueError:
        return []
