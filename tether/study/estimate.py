"""What a study's units should cost, from the study file's reference rates (`estimate:`).

A coarse model, for planning: training time is environment ticks times the simulator's share
and the updates' share of a tick, over the episodes a run is expected to train (a share of
``episodes.count`` where it stops early); selection and tests are robot-ticks at the evaluation
rate, plus the start-up of each run. A running study rescales it by what its finished units
took.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from learner.config import ExperimentConfig, load_config
from tether.study.results import read_events
from tether.study.spec import Cell, Study, TestPoint

DEFAULT_UPDATE_MS = 11.0
"""One learning update, ms, of a method the study's ``estimate.update_ms`` gives no rate for (a
newly added algorithm): TD3's, the slowest of the four, so that such a plan errs long."""


def estimate_s(root: Path, study: Study, cell: Cell, point: TestPoint | None,
               work: str = "test") -> float:
    """Seconds to train and select ``cell`` (``point`` None), or at ``point`` to do ``work``:
    test it, record the point's kept episodes alone, or play its held-out stream; training
    configs are read relative to ``root``."""
    config = cell_config(root, cell)
    rates = study.estimate
    episode_ticks = config.world.max_ticks * rates.episode_length
    if point is not None:
        episodes = {"test": study.test_episodes, "record": cell.kept_episodes(point),
                    "holdout": study.holdout.episodes if study.holdout else 0}[work]
        robot_ticks = episodes * episode_ticks * point.robots
        return rates.launch_s + robot_ticks / rates.test_robot_ticks_per_s
    trained = expected_episodes(study, config)
    env_ticks = trained * config.world.max_ticks * rates.train_episode_length
    per_tick_s = (cell.robots / rates.sim_robot_ticks_per_s
                  + config.training.updates_per_env_tick
                  * rates.update_ms.get(cell.method, DEFAULT_UPDATE_MS) / 1000)
    checkpoints = math.ceil(trained / config.training.checkpoint_every_episodes)
    tried = len(range(checkpoints)[:: study.selection.every][: study.selection.last])
    selection_s = tried * (rates.launch_s + study.selection.episodes * episode_ticks * cell.robots
                           / rates.test_robot_ticks_per_s)
    return rates.launch_s + env_ticks * per_tick_s + selection_s


def expected_episodes(study: Study, config: ExperimentConfig) -> float:
    """Training episodes a run is planned at: all of ``episodes.count``, or with
    ``training.stop_when`` the study's ``early_stop_share`` of them (where it stops is not
    known before it trains)."""
    share = 1.0 if config.training.stop_when is None else study.estimate.early_stop_share
    return config.episodes.count * share


def cell_config(root: Path, cell: Cell) -> ExperimentConfig:
    """The run config a cell trains with. Read once per version of its file, as the progress
    line asks for every pending unit's: `--retrain` replaces a study directory's copies."""
    path = root / cell.training.config
    return _load(path, _version(path), json.dumps(cell.overrides, sort_keys=True))


def _version(path: Path) -> int | None:
    """When the file last changed (a copy is replaced, never edited in place); None if absent."""
    try:
        return path.stat().st_mtime_ns
    except OSError:
        return None


@lru_cache(maxsize=256)
def _load(path: Path, version: int | None, overrides: str) -> ExperimentConfig:
    return load_config(path, json.loads(overrides))


def spent(out: Path, root: Path, study: Study, found: list[Cell]) -> dict[str, tuple[int, float, float]]:
    """Per kind of unit (``train``, ``test``, ``record``, ``holdout``) done in study directory ``out``: how
    many, their summed wall seconds (events.jsonl) and what the model estimates for them."""
    by_name = {cell.name: cell for cell in found}
    sums: dict[str, tuple[int, float, float]] = {}
    for event in read_events(out):
        kind, name, *point = event["unit"].split() if event["event"] == "done" else ("", "")
        cell = by_name.get(name)
        target = next((p for p, _, _ in cell.points if [p.name] == point), None) if cell else None
        if cell is None or (point and target is None):
            continue
        units, actual, estimated = sums.get(kind, (0, 0.0, 0.0))
        sums[kind] = (units + 1, actual + event["wall_s"],
                      estimated + estimate_s(root, study, cell, target, kind))
    return sums


def measured_scale(out: Path, root: Path, study: Study, found: list[Cell]) -> dict[str, float]:
    """Per kind of unit: what the units done in study directory ``out`` took, over what the
    model estimates for them; empty before any is done."""
    return {kind: actual / estimated
            for kind, (_, actual, estimated) in spent(out, root, study, found).items() if estimated}


def unit_cpus(root: Path, cell: Cell, point: TestPoint | None) -> int:
    """The CPUs a unit reserves: one for a test, whose learner and simulator take strict turns;
    for training one per simulator, since a learner and its simulator mostly take turns too
    (docs/study.md, The engine), so that a 2-core machine trains two cells at once, or trains
    one and tests another, instead of leaving a core idle."""
    return 1 if point is not None else cell_config(root, cell).sims.processes


@dataclass(frozen=True)
class Planned:
    """One unit of a study as the model plans it."""

    cell: Cell
    point: TestPoint | None
    """None for the cell's training and selection."""
    seconds: float
    """The model's estimate, from the study file's rates alone."""
    cpus: int
    """CPUs the unit reserves."""
    work: str = "test"
    """At a point: ``test`` or ``holdout``."""

    @property
    def kind(self) -> str:
        return "train" if self.point is None else self.work


def plan(root: Path, study: Study, found: list[Cell]) -> list[Planned]:
    """Every cell's training, every test point and, for the cells the study holds out, every
    point's held-out stream, estimated."""
    def planned(cell: Cell, point: TestPoint | None, work: str = "test") -> Planned:
        return Planned(cell, point, estimate_s(root, study, cell, point, work),
                       unit_cpus(root, cell, point), work)

    return [unit for cell in found for unit in (
        planned(cell, None), *(planned(cell, p) for p, _, _ in cell.points),
        *(planned(cell, p, "holdout") for p, _, _ in cell.points if cell.held_out(study)))]


def wall_s(units: list[Planned], cpus: int, scale: dict[str, float] | None = None) -> float:
    """Wall seconds of ``units`` on ``cpus`` CPUs, rescaled by ``scale`` per kind: each unit's
    time weighed by the CPUs it reserves and the sum shared by all, as the engine fills them."""
    scale = scale or {}
    return sum(u.seconds * scale.get(u.kind, 1.0) * min(u.cpus, cpus) for u in units) / cpus


def plan_lines(root: Path, study: Study, found: list[Cell], scale: dict[str, float] | None = None,
               cpus: int = 1) -> list[str]:
    """`--dry-run`'s listing: every cell, every test point, and their estimated cost, rescaled
    by ``scale`` (``measured_scale``) where given, and the wall time on ``cpus`` CPUs."""
    scale = scale or {}
    units = plan(root, study, found)
    lines, totals = [], {"train": 0.0, "test": 0.0, "holdout": 0.0}
    for unit in units:
        seconds = unit.seconds * scale.get(unit.kind, 1.0)
        totals[unit.kind] += seconds
        if unit.point is None:
            config = cell_config(root, unit.cell)
            planned = ("" if config.training.stop_when is None else
                       f" ({expected_episodes(study, config):.0f} planned: it stops early)")
            lines.append(f"{unit.cell.name}: train {config.episodes.count} episodes{planned} "
                         f"with {unit.cell.training.config} ({hours(seconds)})")
            continue
        if unit.kind == "holdout":
            lines.append(f"    holdout {unit.point.name}: {study.holdout.episodes} episodes of run "
                         f"seed {study.holdout.stream_seed}'s validation stream ({hours(seconds)})")
            continue
        experiments, record = next((e, r) for p, e, r in unit.cell.points if p == unit.point)
        kept = f", {record} kept as message logs" if record else ""
        lines.append(f"    test {unit.point.name}: {study.test_episodes} episodes{kept} "
                     f"[{', '.join(experiments)}] ({hours(seconds)})")
    points = sum(len(c.points) for c in found)
    held = sum(u.kind == "holdout" for u in units)
    holdouts = (f", {held} held-out points of {study.holdout.episodes} episodes "
                f"({hours(totals['holdout'])})" if held else "")
    basis = ("the study file's `estimate:` rates" if not scale else "the study file's `estimate:` "
             "rates, rescaled by the units already done there: " + ", ".join(
                 f"{kind} x{factor:.2f}" for kind, factor in sorted(scale.items())))
    lines.append(f"{len(found)} training cells, {points} test points, "
                 f"{points * study.test_episodes:,} test episodes; estimated {hours(totals['train'])} "
                 f"of training and {hours(totals['test'])} of tests{holdouts} on one "
                 "learner+simulator pair "
                 f"({basis}); about {hours(wall_s(units, cpus, scale))} of wall time on {cpus} CPUs, "
                 "each unit weighed by the CPUs it reserves")
    return lines


def hours(seconds: float) -> str:
    """Seconds as minutes or hours, for a line of text."""
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"
