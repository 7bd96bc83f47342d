"""What a study's units should cost, from the study file's reference rates (`estimate:`).

A coarse model, for planning: training time is environment ticks times the simulator's share
and the updates' share of a tick; selection and tests are robot-ticks at the evaluation rate,
plus the start-up of each run. A running study rescales it by what its finished units took.
"""

from __future__ import annotations

import math
from pathlib import Path

from learner.config import ExperimentConfig, load_config
from tether.study.spec import Cell, Study, TestPoint


def estimate_s(root: Path, study: Study, cell: Cell, point: TestPoint | None) -> float:
    """Seconds to train and select ``cell`` (``point`` None) or to test it at ``point``;
    training configs are read relative to ``root``."""
    config = cell_config(root, cell)
    rates = study.estimate
    episode_ticks = config.world.max_ticks * rates.episode_length
    if point is not None:
        robot_ticks = study.test_episodes * episode_ticks * point.robots
        return rates.launch_s + robot_ticks / rates.test_robot_ticks_per_s
    env_ticks = config.episodes.count * episode_ticks
    per_tick_s = (cell.robots / rates.sim_robot_ticks_per_s
                  + config.training.updates_per_env_tick * rates.update_ms[cell.method] / 1000)
    checkpoints = math.ceil(config.episodes.count / config.training.checkpoint_every_episodes)
    tried = len(range(checkpoints)[:: study.selection.every][: study.selection.last])
    selection_s = tried * (rates.launch_s + study.selection.episodes * episode_ticks * cell.robots
                           / rates.test_robot_ticks_per_s)
    return rates.launch_s + env_ticks * per_tick_s + selection_s


def cell_config(root: Path, cell: Cell) -> ExperimentConfig:
    """The run config a cell trains with."""
    return load_config(root / cell.training.config, cell.overrides)


def plan_lines(root: Path, study: Study, found: list[Cell]) -> list[str]:
    """`--dry-run`'s listing: every cell, every test point, and their estimated cost."""
    lines, total_train, total_test, episodes = [], 0.0, 0.0, 0
    for cell in found:
        config = cell_config(root, cell)
        train_s = estimate_s(root, study, cell, None)
        total_train += train_s
        lines.append(f"{cell.name}: train {config.episodes.count} episodes with "
                     f"{cell.training.config} ({_h(train_s)})")
        for point, experiments, record in cell.points:
            test_s = estimate_s(root, study, cell, point)
            total_test += test_s
            episodes += study.test_episodes
            kept = f", {record} kept as message logs" if record else ""
            lines.append(f"    test {point.name}: {study.test_episodes} episodes{kept} "
                         f"[{', '.join(experiments)}] ({_h(test_s)})")
    points = sum(len(c.points) for c in found)
    lines.append(f"{len(found)} training cells, {points} test points, {episodes:,} test episodes; "
                 f"estimated {_h(total_train)} of training and {_h(total_test)} of tests on one "
                 "learner+simulator pair (reference rates of the study file's `estimate:`)")
    return lines


def _h(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"
