"""A search-space file (configs/tune/*.yaml): which run-config keys a search draws, over which
ranges, and what every trial trains on and is judged by. Every key is in docs/tuning.md.

A trial is one draw of ``params``; it trains one `tether run` per condition and seed, each with
the early stop (``training.stop_when``: validation on the validation seeds), and its value is
the environment ticks (or episodes) those runs took to reach the validation target.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from learner.config import ConfigError, load_config, read_yaml
from protocol.schema import SchemaError, from_dict

OWNED_KEYS = ("name", "runs_dir", "seed", "checkpoint", "episodes.count", "episodes.seed_stream")
"""Run keys the search decides itself (the run's name and place, its seed, its episode budget)
or must never change: training on, or validating against, another seed stream than the
early stop's would look at the test seeds."""


@dataclass(frozen=True)
class Param:
    """One searched key: a range from ``low`` to ``high`` (on a log scale, or in steps), or a
    list of ``choices``."""

    low: float | None = None
    """Smallest value of a range."""
    high: float | None = None
    """Largest value of a range."""
    log: bool = False
    """Draw the range on a log scale (learning rates, decay rates)."""
    step: float | None = None
    """Draw only ``low + k * step``; not with ``log``."""
    type: Literal["float", "int"] = "float"
    """int: the range holds whole numbers (n-step, target intervals)."""
    choices: tuple[Any, ...] | None = None
    """A categorical key instead of a range: these values (lists such as network sizes too)."""

    def __post_init__(self) -> None:
        if self.choices is not None:
            if self.low is not None or self.high is not None or self.log or self.step is not None:
                raise ValueError("choices go alone: no low, high, log or step with them")
            if not self.choices:
                raise ValueError("choices: at least one")
            return
        if self.low is None or self.high is None:
            raise ValueError("a range needs low and high (or give choices)")
        if not self.low < self.high:
            raise ValueError(f"low must be below high, got {self.low:g} and {self.high:g}")
        if self.log and (self.step is not None or self.low <= 0):
            raise ValueError("log needs low > 0 and no step")
        if self.type == "int" and (self.low != int(self.low) or self.high != int(self.high)
                                   or (self.step is not None and self.step != int(self.step))):
            raise ValueError("type int needs whole low, high and step")


@dataclass(frozen=True)
class Objective:
    """What a trial's value counts: less is better."""

    measure: Literal["env_ticks", "episodes"] = "env_ticks"
    """env_ticks: world ticks of the training episodes up to the stopping checkpoint (every
    robot of a world moves in one tick); episodes: those episodes. Neither depends on load."""
    penalty: float = 1.0
    """A run that misses the target counts the whole budget times (1 + penalty x shortfall),
    the shortfall being how far its best validation stayed below the target (0 to 1)."""

    def __post_init__(self) -> None:
        if self.penalty < 0:
            raise ValueError(f"penalty must be >= 0, got {self.penalty}")


@dataclass(frozen=True)
class Budget:
    """How much the search may spend."""

    trials: int = 20
    """Finished trials (complete or pruned) the search runs to."""
    episodes: int = 300
    """Training episodes per run at most (`episodes.count`): a run that has not reached the
    target by then has missed it."""

    def __post_init__(self) -> None:
        if self.trials < 1 or self.episodes < 1:
            raise ValueError(f"trials and episodes must be >= 1, got {self.trials} and {self.episodes}")


@dataclass(frozen=True)
class Pruner:
    """Stopping trials whose validation lags the others' at the same checkpoint."""

    kind: Literal["median", "none"] = "median"
    """median: Optuna's MedianPruner; none: every trial runs to its end."""
    startup_trials: int = 4
    """Prune nothing until this many trials have finished."""
    warmup_steps: int = 0
    """Prune no trial before this step (its first run's episodes)."""


@dataclass(frozen=True)
class Sampler:
    """Optuna's TPE sampler."""

    seed: int = 0
    """Root of the sampler's draws (with the searcher's index and the trials already stored)."""
    startup_trials: int = 8
    """Random trials before TPE models the results."""


@dataclass(frozen=True)
class Space:
    """A search-space file."""

    name: str
    """The Optuna study's name in the storage."""
    base: str
    """The run config every trial starts from (relative to the current directory)."""
    params: dict[str, Any]
    """Per dotted run key: a Param."""
    conditions: dict[str, Any]
    """Per condition name: dotted overrides that make the base config that condition."""
    set: dict[str, Any] = field(default_factory=dict)
    """Dotted overrides for every run of every trial (e.g. the validation target)."""
    seeds: tuple[int, ...] = (100,)
    """Training seeds: every condition is trained once per seed in each trial."""
    objective: Objective = field(default_factory=Objective)
    budget: Budget = field(default_factory=Budget)
    pruner: Pruner = field(default_factory=Pruner)
    sampler: Sampler = field(default_factory=Sampler)
    heartbeat_s: int = 60
    """Seconds between a running trial's heartbeats; one silent for twice as long
    (a killed searcher on another machine) is failed and run again with the same params."""
    retries: int = 2
    """Times a trial whose searcher was killed or interrupted is run again with the same params
    (not one whose run failed: it would fail again)."""


@dataclass(frozen=True)
class Run:
    """One training run of a trial: a condition and a seed."""

    condition: str
    seed: int

    @property
    def name(self) -> str:
        return f"{self.condition}-s{self.seed}"


class SpaceError(ConfigError):
    """A search-space file the search cannot use; the message names the key."""


def load_space(path: str | Path) -> tuple[Space, dict[str, Any]]:
    """The space in ``path`` and its plain data, checked key by key."""
    data = read_yaml(path, "search space")
    return parse_space(data, str(path)), data


def parse_space(data: Any, source: str = "space") -> Space:
    try:
        space = from_dict(Space, data)
        space = replace(space, params={key: from_dict(Param, value, f"params.{key}")
                                       for key, value in space.params.items()})
    except SchemaError as err:
        raise SpaceError(f"{source}: {err}") from None
    for name, overrides in space.conditions.items():
        if not isinstance(overrides or {}, dict):
            raise SpaceError(f"{source}: conditions.{name}: expected a mapping of dotted run keys "
                             "(e.g. episodes.robots: 8), or {} for the base config as it is")
    space = replace(space, conditions={k: dict(v or {}) for k, v in space.conditions.items()})
    _check(space, source)
    return space


def _check(space: Space, source: str) -> None:
    if not space.params:
        raise SpaceError(f"{source}: params: at least one key to search")
    if not space.conditions:
        raise SpaceError(f"{source}: conditions: at least one")
    if not space.seeds or len(set(space.seeds)) != len(space.seeds):
        raise SpaceError(f"{source}: seeds: at least one, each once")
    if space.heartbeat_s <= 0 or space.retries < 0:
        raise SpaceError(f"{source}: heartbeat_s must be > 0 and retries >= 0")
    where = {"params": list(space.params), "set": list(space.set),
             **{f"conditions.{name}": list(keys) for name, keys in space.conditions.items()}}
    for section, keys in where.items():
        for key in keys:
            if any(key == owned or key.startswith(owned + ".") for owned in OWNED_KEYS):
                raise SpaceError(f"{source}: {section}: {key} is set by the search itself "
                                 f"(not allowed: {', '.join(OWNED_KEYS)}; budget.episodes sets "
                                 "episodes.count)")


def runs(space: Space) -> list[Run]:
    """The runs of every trial, in the order a trial trains them: conditions, then seeds."""
    return [Run(condition, seed) for condition in space.conditions for seed in space.seeds]


def run_overrides(space: Space, values: dict[str, Any], run: Run) -> dict[str, Any]:
    """The `tether run --set` pairs of one run of a trial whose params have these run values."""
    return {**space.set, **values, **space.conditions[run.condition],
            "seed": run.seed, "episodes.count": space.budget.episodes,
            "progress_bar": False, "message_log": False}


def suggest(trial: Any, space: Space) -> dict[str, Any]:
    """Draw every param of ``space`` for an Optuna ``trial``; the values as Optuna stores them."""
    drawn = {}
    for key, param in space.params.items():
        if param.choices is not None:
            drawn[key] = trial.suggest_categorical(key, [_stored(c) for c in param.choices])
        elif param.type == "int":
            drawn[key] = trial.suggest_int(key, int(param.low), int(param.high),
                                           step=int(param.step or 1), log=param.log)
        else:
            drawn[key] = trial.suggest_float(key, param.low, param.high, step=param.step, log=param.log)
    return drawn


def run_values(space: Space, params: dict[str, Any]) -> dict[str, Any]:
    """Drawn params as the run keys take them: a choice that is a list was stored as its JSON."""
    return {key: next(c for c in space.params[key].choices if _stored(c) == value)
            if space.params[key].choices is not None else value for key, value in params.items()}


def _stored(choice: Any) -> Any:
    """Optuna stores only plain choices (None, bool, int, float, str): a list goes as JSON."""
    return json.dumps(choice) if isinstance(choice, list | tuple) else choice


def check_runs(space: Space, base: Path) -> None:
    """Load every run's config with each param at both ends of its range (first and last
    choice) now, so that a misspelt key or a bad value fails before anything runs."""
    for run in runs(space):
        for last in (False, True):
            values = {key: _end(param, last) for key, param in space.params.items()}
            try:
                config = load_config(base, run_overrides(space, values, run))
            except ConfigError as err:
                raise SpaceError(f"condition {run.condition}: {err}") from None
            if config.training.stop_when is None:
                raise SpaceError(f"condition {run.condition}: {base} has no training.stop_when: a "
                                 "trial is judged by the time to its validation target (set one)")


def _end(param: Param, last: bool) -> Any:
    if param.choices is not None:
        return param.choices[-1 if last else 0]
    value = param.high if last else param.low
    return int(value) if param.type == "int" else value
