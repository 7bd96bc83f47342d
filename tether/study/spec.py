"""A study file and what it expands to: training cells and, per cell, the points it is tested at.

A study is a product of independent pieces, as in BenchMARL: every method × training kind ×
seed is one *cell*, trained by a plain `tether run`, selected on validation seeds and tested
at every *test point* that some experiment asks of it. Cells the experiments share (the
4-robot open model serves scalability, resilience and obstacles) are trained once, and a point
two experiments share is tested once. See docs/study.md for every key.
"""

from __future__ import annotations

import fnmatch
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from learner.config import LEARNING_POLICIES, ConfigError, load_config, read_yaml
from protocol.scenarios import ScenarioParams, from_flat
from protocol.schema import SchemaError, from_dict
from protocol.world import GATE_OPEN_M

KIND_PATTERN = re.compile(r"^(?P<robots>[1-9]\d*)r-(?P<condition>[a-z][a-z0-9]*)$")
"""A training kind names the team size and the condition: ``4r-open``, ``8r-fail50``."""


def kind_name(robots: int, condition: str) -> str:
    """The training kind of ``robots`` on ``condition`` (what KIND_PATTERN reads back)."""
    return f"{robots}r-{condition}"


@dataclass(frozen=True)
class MethodTraining:
    """How a method's cells are trained: a `tether run` config and overrides of its keys."""

    config: str
    """The run config each cell starts from (relative to the current directory)."""
    set: dict[str, Any] = field(default_factory=dict)
    """Dotted overrides, as `tether run --set` takes them."""
    label: str = ""
    """How the report names this training (e.g. "throughput mode"); default: the file name."""
    conditions: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per condition name, dotted overrides for this method's cells of that condition alone,
    after the condition's own ``set``: a recipe's overlay where one condition needs it."""
    kinds: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per training kind (``8r-open``), dotted overrides for this method's cells of that kind
    alone, after its condition's overlay: where one team size needs what the others do not."""

    def overlay(self, robots: int, condition: str) -> dict[str, Any]:
        """The overrides this method's cells of ``robots`` on ``condition`` take beyond the
        recipe: the condition's overlay, then the kind's."""
        return {**self.conditions.get(condition, {}), **self.kinds.get(kind_name(robots, condition), {})}


@dataclass(frozen=True)
class Condition:
    """A training condition, the part of a cell's name after the team size."""

    scenario: str = "open"
    """open, cylinders, gate or a plug-in's (docs/scenarios.md)."""
    obstacles: int = 0
    """cylinders scenario: discs in every training episode."""
    params: dict[str, Any] = field(default_factory=dict)
    """The scenario's other parameters (a plug-in's), as `episodes.scenario_params`."""
    failures: float = 0.0
    """Up to this share of the robots fail in a training episode."""
    gate_curriculum: bool = False
    """gate scenario: shrink the opening over training (`episodes.gate_curriculum`)."""
    set: dict[str, Any] = field(default_factory=dict)
    """Further overrides for cells of this condition (e.g. more episodes for the gate)."""

    def __post_init__(self) -> None:
        self.settings()

    def settings(self) -> ScenarioParams:
        """The scenario's parameters in every training episode (the gate's before a curriculum)."""
        return from_flat(self.scenario, {"obstacles": self.obstacles}, self.params)


@dataclass(frozen=True)
class TestPoint:
    """One test setting; robots left out means the team size the cell was trained with."""

    robots: int | None = None
    scenario: str = "open"
    obstacles: int = 0
    gate_opening_m: float = GATE_OPEN_M
    params: dict[str, Any] = field(default_factory=dict, hash=False)
    """The scenario's other parameters (a plug-in's); a point is hashed without them."""
    failures: float = 0.0

    def __post_init__(self) -> None:
        if self.robots is not None and self.robots < 1:
            raise ValueError(f"robots must be >= 1, got {self.robots}")
        if not 0.0 <= self.failures <= 1.0:
            raise ValueError(f"failures must be in [0, 1], got {self.failures}")
        self.settings()
        if (self.scenario == "cylinders") != (self.obstacles > 0):
            raise ValueError("obstacles > 0 goes with scenario: cylinders, and only with it")

    def settings(self) -> ScenarioParams:
        """The scenario's parameters at this point."""
        return from_flat(self.scenario, {"obstacles": self.obstacles,
                                         "gate_opening_m": self.gate_opening_m}, self.params)

    @property
    def name(self) -> str:
        """``4r-open``, ``2r-cyl4``, ``4r-gate4``, ``8r-open-fail25``: the scenario's ``tag``."""
        failing = f"-fail{round(self.failures * 100)}" if self.failures else ""
        return f"{self.robots}r-{self.settings().tag()}{failing}"


@dataclass(frozen=True)
class Experiment:
    """Which kinds of cell an experiment trains and where it tests each of them."""

    train: tuple[str, ...]
    """Training kinds, ``NROBOTSr-CONDITION``."""
    test: tuple[TestPoint, ...]
    record_episodes: int = 0
    """Keep message logs of this many episodes of each test point, for trajectory figures."""


@dataclass(frozen=True)
class Selection:
    """`tether select` on every cell's checkpoints, on validation seeds."""

    episodes: int = 20
    every: int = 1
    last: int | None = None


@dataclass(frozen=True)
class Holdout:
    """A second measurement of the models, on episodes no run of the study ever saw: the
    validation stream of a run seed the study does not train with. Training validates (early
    stop) and selection chooses on each cell's own seed's stream, and a recipe is tuned on
    streams of seeds outside the study; a stream kept out of all of them tells whether the test
    seeds flatter the models (docs/study.md, The held-out stream)."""

    stream_seed: int
    """The run seed whose validation stream the models play: not one of the study's ``seeds``."""
    episodes: int = 100
    """Episodes per test point."""
    seeds: tuple[int, ...] = (0,)
    """The training seeds whose cells are measured so: a subset of the study's ``seeds``."""


@dataclass(frozen=True)
class Estimate:
    """Reference rates for `--dry-run`'s cost estimate, until the study's own finished cells
    give measured ones (docs/study.md says where they were measured)."""

    sim_robot_ticks_per_s: float = 20_000.0
    """Simulator and pipeline while training, robot-ticks per second."""
    update_ms: dict[str, float] = field(default_factory=lambda: {
        "dqn": 1.1, "ddqn": 1.1, "ddpg": 8.0, "td3": 11.0})
    """One learning update, ms, per method."""
    test_robot_ticks_per_s: float = 80_000.0
    """A greedy evaluation with many environments per simulator, robot-ticks per second."""
    episode_length: float = 0.7
    """Share of ``world.max_ticks`` a greedy episode (selection, tests) lasts, on average."""
    train_episode_length: float = 0.95
    """Share of ``world.max_ticks`` an exploring training episode lasts: most time out."""
    early_stop_share: float = 0.5
    """Share of ``episodes.count`` a run with ``training.stop_when`` trains before it stops."""
    launch_s: float = 6.0
    """Starting and stopping the processes of one run."""


@dataclass(frozen=True)
class Study:
    """A study file (configs/studies/*.yaml)."""

    name: str
    methods: tuple[str, ...]
    training: dict[str, Any]
    """Per method: a MethodTraining."""
    conditions: dict[str, Any]
    """Per condition name: a Condition."""
    experiments: dict[str, Any]
    """Per experiment name: an Experiment."""
    seeds: tuple[int, ...] = (0,)
    """Training seeds: each cell is trained once per seed (named ``-sSEED`` if several)."""
    set: dict[str, Any] = field(default_factory=dict)
    """Overrides for every cell's training and tests (e.g. a shorter ``world.max_ticks``)."""
    selection: Selection = field(default_factory=Selection)
    test_episodes: int = 500
    """Test episodes per test point, on the fixed test seeds."""
    test_envs: int = 64
    """Environments per simulator in a test run: episodes do not depend on the batching."""
    retries: int = 2
    """A failed piece of work is tried again this many times before the study reports it."""
    keep_replay: bool = False
    """Keep a trained cell's replay memory (its run's last resume point, most of the run's disk)
    for `tether run --resume` to train it on; off, it is deleted once the model is kept."""
    paper: str | None = None
    """YAML file of the paper's numbers that the report sets beside ours."""
    holdout: Holdout | None = None
    """Also play these cells' models at every test point on a stream nobody tuned on."""
    estimate: Estimate = field(default_factory=Estimate)


@dataclass(frozen=True)
class Cell:
    """One model to train: a method, a training kind and a seed."""

    name: str
    method: str
    seed: int
    robots: int
    condition: str
    settings: Condition
    """What the condition means (scenario, obstacles, failures, curriculum)."""
    training: MethodTraining
    overrides: dict[str, Any]
    """`tether run --set` pairs that make the method's config this cell's run."""
    points: tuple[tuple[TestPoint, tuple[str, ...], int], ...]
    """Each distinct test point, the experiments that asked for it, and episodes to record."""

    @property
    def kind(self) -> str:
        return kind_name(self.robots, self.condition)

    def held_out(self, study: Study) -> bool:
        """Whether the study measures this cell on its held-out stream too."""
        return study.holdout is not None and self.seed in study.holdout.seeds

    def kept_episodes(self, point: TestPoint) -> int:
        """How many of ``point``'s first test episodes are kept as message logs."""
        return next(kept for p, _, kept in self.points if p == point)


class StudyError(ConfigError):
    """A study file the runner cannot use; the message names the key."""


def load_study(path: str | Path) -> tuple[Study, dict[str, Any]]:
    """The study in ``path`` and its plain data, checked key by key."""
    data = read_yaml(path, "study")
    return parse_study(data, str(path)), data


def parse_study(data: Any, source: str = "study") -> Study:
    try:
        study = from_dict(Study, data)
        study = replace(
            study,
            training={m: from_dict(MethodTraining, v, f"training.{m}") for m, v in study.training.items()},
            conditions={c: from_dict(Condition, v or {}, f"conditions.{c}")
                        for c, v in study.conditions.items()},
            experiments={e: from_dict(Experiment, v, f"experiments.{e}")
                         for e, v in study.experiments.items()},
        )
    except SchemaError as err:
        raise StudyError(f"{source}: {err}") from None
    _check(study, source)
    return study


def _check(study: Study, source: str) -> None:
    trained = sorted({kind for e in study.experiments.values() for kind in e.train})
    for method in study.methods:
        if method not in LEARNING_POLICIES:
            raise StudyError(f"{source}: methods: {method!r} is not a learning method "
                             f"(allowed: {', '.join(LEARNING_POLICIES)})")
        if method not in study.training:
            raise StudyError(f"{source}: training.{method}: required for method {method}")
        for name in study.training[method].conditions:
            if name not in study.conditions:
                raise StudyError(f"{source}: training.{method}.conditions: {name!r} is not under "
                                 f"conditions (allowed: {', '.join(sorted(study.conditions))})")
        for kind in study.training[method].kinds:
            if kind not in trained:
                raise StudyError(f"{source}: training.{method}.kinds: {kind!r} is not a kind "
                                 f"any experiment trains (allowed: {', '.join(trained)})")
    for name, experiment in study.experiments.items():
        for kind in experiment.train:
            match = KIND_PATTERN.match(kind)
            if not match:
                raise StudyError(f"{source}: experiments.{name}.train: {kind!r} is not "
                                 "NROBOTSr-CONDITION (e.g. 4r-open)")
            if match["condition"] not in study.conditions:
                raise StudyError(f"{source}: experiments.{name}.train: condition "
                                 f"{match['condition']!r} of {kind} is not under conditions "
                                 f"(allowed: {', '.join(sorted(study.conditions))})")
    if study.test_episodes < 1 or study.test_envs < 1 or study.retries < 0:
        raise StudyError(f"{source}: test_episodes and test_envs must be >= 1, retries >= 0")
    if not study.seeds:
        raise StudyError(f"{source}: seeds: at least one")
    if study.holdout is not None:
        _check_holdout(study.holdout, study.seeds, source)


def _check_holdout(holdout: Holdout, seeds: tuple[int, ...], source: str) -> None:
    allowed = ", ".join(map(str, seeds))
    if holdout.stream_seed in seeds:
        raise StudyError(f"{source}: holdout.stream_seed: {holdout.stream_seed} is a training "
                         f"seed of the study, whose cells validate on its stream (seeds: {allowed})")
    unknown = sorted(set(holdout.seeds) - set(seeds))
    if unknown or not holdout.seeds:
        raise StudyError(f"{source}: holdout.seeds: {unknown or '[]'} are not training seeds of "
                         f"the study (allowed: a non-empty subset of {allowed})")
    if holdout.episodes < 1:
        raise StudyError(f"{source}: holdout.episodes must be >= 1, got {holdout.episodes}")


def cells(study: Study) -> list[Cell]:
    """Every cell of the study, in the order of methods, first use of a kind, and seeds."""
    kinds: dict[str, dict[TestPoint, tuple[list[str], int]]] = {}
    for name, experiment in study.experiments.items():
        for kind in experiment.train:
            robots = int(KIND_PATTERN.match(kind)["robots"])
            points = kinds.setdefault(kind, {})
            for point in experiment.test:
                point = replace(point, robots=point.robots or robots)
                asked, record = points.get(point, ([], 0))
                points[point] = ([*asked, name], max(record, experiment.record_episodes))
    found = []
    for method in study.methods:
        for kind, points in kinds.items():
            match = KIND_PATTERN.match(kind)
            for seed in study.seeds:
                suffix = f"-s{seed}" if len(study.seeds) > 1 else ""
                found.append(_cell(study, method, int(match["robots"]), match["condition"], seed,
                                   suffix, tuple((p, tuple(e), r) for p, (e, r) in points.items())))
    return found


def _cell(study: Study, method: str, robots: int, condition_name: str, seed: int, suffix: str,
          points: tuple) -> Cell:
    condition: Condition = study.conditions[condition_name]
    name = f"{method}-{kind_name(robots, condition_name)}{suffix}"
    training = study.training[method]
    overrides = {**study.set, **training.set, **condition.set,
                 **training.overlay(robots, condition_name),
                 "name": name, "seed": seed, "progress_bar": False, "message_log": False,
                 "episodes.robots": robots, "episodes.scenario": condition.scenario,
                 "episodes.obstacles": condition.obstacles, "episodes.scenario_params": condition.params,
                 "episodes.failure_max_fraction": condition.failures,
                 "episodes.gate_curriculum.enabled": condition.gate_curriculum}
    return Cell(name=name, method=method, seed=seed, robots=robots, condition=condition_name,
                settings=condition, training=training, overrides=overrides, points=points)


def matching(found: list[Cell], patterns: list[str] | None, flag: str = "--only") -> list[Cell]:
    """The cells whose names match any of the shell-style ``patterns`` (all when none); the
    error names the ``flag`` that gave them."""
    if not patterns:
        return found
    chosen = [c for c in found if any(fnmatch.fnmatchcase(c.name, p) for p in patterns)]
    if not chosen:
        raise StudyError(f"{flag} {' '.join(patterns)}: no cell matches "
                         f"(cells: {', '.join(c.name for c in found)})")
    return chosen


def check_cell_configs(root: Path, found: list[Cell]) -> None:
    """Load every cell's run config (relative to ``root``) now, so that a bad key fails
    before anything runs."""
    for cell in found:
        try:
            config = load_config(root / cell.training.config, cell.overrides)
        except ConfigError as err:
            raise StudyError(f"cell {cell.name}: {err}") from None
        if config.policy != cell.method:
            raise StudyError(f"training.{cell.method}.config: {cell.training.config} trains "
                             f"{config.policy}, not {cell.method}")
