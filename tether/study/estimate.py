"""What a study's units should cost, from the study file's reference rates (`estimate:`).

A coarse model, for planning: training time is environment ticks times the simulator's share
and the updates' share of a tick; selection and tests are robot-ticks at the evaluation rate,
plus the start-up of each run. A running study rescales it by what its finished units took.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

from learner.config import ExperimentConfig, load_config
from tether.study.results import read_events
from tether.study.spec import Cell, Study, TestPoint

DEFAULT_UPDATE_MS = 11.0
"""One learning update, ms, of a method the study's ``estimate.update_ms`` gives no rate for (a
newly added algorithm): TD3's, the slowest of the four, so that such a plan errs long."""


def estimate_s(root: Path, study: Study, cell: Cell, point: TestPoint | None,
               record_only: bool = False) -> float:
    """Seconds to train and select ``cell`` (``point`` None), to test it at ``point``, or with
    ``record_only`` to record the point's kept episodes alone; training configs are read
    relative to ``root``."""
    config = cell_config(root, cell)
    rates = study.estimate
    episode_ticks = config.world.max_ticks * rates.episode_length
    if point is not None:
        episodes = cell.kept_episodes(point) if record_only else study.test_episodes
        robot_ticks = episodes * episode_ticks * point.robots
        return rates.launch_s + robot_ticks / rates.test_robot_ticks_per_s
    env_ticks = config.episodes.count * episode_ticks
    per_tick_s = (cell.robots / rates.sim_robot_ticks_per_s
                  + config.training.updates_per_env_tick
                  * rates.update_ms.get(cell.method, DEFAULT_UPDATE_MS) / 1000)
    checkpoints = math.ceil(config.episodes.count / config.training.checkpoint_every_episodes)
    tried = len(range(checkpoints)[:: study.selection.every][: study.selection.last])
    selection_s = tried * (rates.launch_s + study.selection.episodes * episode_ticks * cell.robots
                           / rates.test_robot_ticks_per_s)
    return rates.launch_s + env_ticks * per_tick_s + selection_s


def cell_config(root: Path, cell: Cell) -> ExperimentConfig:
    """The run config a cell trains with. Read once per study run: a study directory's copies
    of its configs do not change under it, and the progress line asks for every pending unit's."""
    return _load(root / cell.training.config, json.dumps(cell.overrides, sort_keys=True))


@lru_cache(maxsize=256)
def _load(path: Path, overrides: str) -> ExperimentConfig:
    return load_config(path, json.loads(overrides))


def measured_scale(out: Path, root: Path, study: Study, found: list[Cell]) -> dict[str, float]:
    """Per kind of unit (``train``, ``test``): what the units done in study directory ``out``
    took, over what the model estimates for them; empty before any is done."""
    by_name = {cell.name: cell for cell in found}
    spent: dict[str, list[float]] = {}
    for event in read_events(out):
        kind, name, *point = event["unit"].split() if event["event"] == "done" else ("", "")
        cell = by_name.get(name)
        target = next((p for p, _, _ in cell.points if [p.name] == point), None) if cell else None
        if cell is None or (point and target is None):
            continue
        actual, estimated = spent.setdefault(kind, [0.0, 0.0])
        spent[kind] = [actual + event["wall_s"],
                       estimated + estimate_s(root, study, cell, target, kind == "record")]
    return {kind: actual / estimated for kind, (actual, estimated) in spent.items() if estimated}


def plan_lines(root: Path, study: Study, found: list[Cell],
               scale: dict[str, float] | None = None) -> list[str]:
    """`--dry-run`'s listing: every cell, every test point, and their estimated cost, rescaled
    by ``scale`` (``measured_scale``) where given."""
    scale = scale or {}
    lines, total_train, total_test, episodes = [], 0.0, 0.0, 0
    for cell in found:
        config = cell_config(root, cell)
        train_s = estimate_s(root, study, cell, None) * scale.get("train", 1.0)
        total_train += train_s
        lines.append(f"{cell.name}: train {config.episodes.count} episodes with "
                     f"{cell.training.config} ({_h(train_s)})")
        for point, experiments, record in cell.points:
            test_s = estimate_s(root, study, cell, point) * scale.get("test", 1.0)
            total_test += test_s
            episodes += study.test_episodes
            kept = f", {record} kept as message logs" if record else ""
            lines.append(f"    test {point.name}: {study.test_episodes} episodes{kept} "
                         f"[{', '.join(experiments)}] ({_h(test_s)})")
    points = sum(len(c.points) for c in found)
    basis = ("the study file's `estimate:` rates" if not scale else "the study file's `estimate:` "
             "rates, rescaled by the units already done there: " + ", ".join(
                 f"{kind} x{factor:.2f}" for kind, factor in sorted(scale.items())))
    lines.append(f"{len(found)} training cells, {points} test points, {episodes:,} test episodes; "
                 f"estimated {_h(total_train)} of training and {_h(total_test)} of tests on one "
                 f"learner+simulator pair ({basis})")
    return lines


def _h(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"
