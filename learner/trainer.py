"""Training through the pipeline: turn each Step into transitions, act, learn after replying.

One network acts for every robot of every environment (centralised training, decentralised
execution; docs/task.md, The learners). A transition is (a live robot's observation, its action,
its reward, its next observation); it is stored only when the robot was alive at both ends, so a failed robot
teaches nothing. A time-out is stored as truncated, not terminated, so bootstrapping goes on.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from learner.algorithms import Algorithm, Device
from learner.checkpoint import load_checkpoint, save_checkpoint
from learner.controller import ActRequest, on_acting_rows, status_mask
from learner.export import algorithm_of, is_export, load_export
from learner.n_step import NStepReturns, Transitions
from learner.path_distance import PathDistance
from learner.progress_reward import goal_distance, progress_rewards
from learner.provenance import provenance
from learner.records import EpisodeRecord
from learner.replay import ReplayBuffer
from protocol.messages import EnvStatus, Step
from protocol.world import CYLINDER_RADIUS_M

CONTINUING = status_mask(EnvStatus.RUNNING, EnvStatus.DONE)
"""Envs whose Step ends a transition that began on the Step before."""


@dataclass
class Pending:
    """One simulator's last observations and the actions taken on them, per env."""

    starts: np.ndarray  # row offset of each env in the last Step
    status: np.ndarray
    obs: np.ndarray
    actions: np.ndarray
    alive: np.ndarray
    goal_distance: np.ndarray | None  # (E,) m, where progress is rewarded


@dataclass
class LossMeter:
    """Mean of the learning losses since the last episode ended."""

    total: float = 0.0
    count: int = 0
    last: dict[str, float] = field(default_factory=dict)

    def add(self, metrics: dict[str, float]) -> None:
        self.last = metrics
        self.total += metrics.get("loss", metrics.get("critic_loss", 0.0))
        self.count += 1

    def take(self) -> float | None:
        mean = self.total / self.count if self.count else None
        self.total, self.count = 0.0, 0
        return mean


class TrainingController:
    """Acts with exploration, fills the replay memory, and runs the learning updates."""

    record_fields = ("loss", "exploration", "learn_steps", "replay_size")

    def __init__(
        self,
        algorithm: Algorithm,
        replay: ReplayBuffer,
        *,
        name: str,
        seed: int,
        updates_per_env_tick: float,
        config_data: dict[str, Any],
    ) -> None:
        self.algorithm = algorithm
        self.replay = replay
        self.name = name
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
        self.updates_per_env_tick = updates_per_env_tick
        self.config_data = config_data
        self.episodes = 0
        self.env_ticks = 0
        self._pending: dict[str, Pending] = {}
        self._paths: dict[str, dict[int, PathDistance]] = {}  # sim -> env -> its episode's walls
        settings = algorithm.config
        self._n_step = (NStepReturns(settings.n_step, settings.gamma, settings.terminal_on_timeout)
                        if settings.n_step > 1 else None)
        self._update_credit = 0.0
        self._losses = LossMeter()

    def actions(self, requests: list[ActRequest]) -> list[np.ndarray]:
        space = self.algorithm.space
        distances = [self._goal_distance(request.sim, request.step) for request in requests]
        for request, distance in zip(requests, distances, strict=True):
            self._store(request.sim, request.step, request.starts, distance)
        explore = functools.partial(self.algorithm.act, explore=True)
        acted = on_acting_rows(requests, explore, space.action_shape, space.action_dtype)
        wheels = []
        for (sim, step, acting, starts, acting_envs), chosen, distance in zip(
                requests, acted, distances, strict=True):
            self._pending[sim] = Pending(starts, step.status, step.obs, chosen, step.alive, distance)
            self.env_ticks += acting_envs
            self._update_credit += acting_envs * self.updates_per_env_tick
            wheel = space.to_wheel_deltas(chosen)
            wheel[~acting] = 0.0
            wheels.append(wheel)
        return wheels

    def after_reply(self) -> None:
        learning_starts = self.algorithm.config.learning_starts
        batch_size = self.algorithm.config.batch_size
        while self._update_credit >= 1.0:
            self._update_credit -= 1.0
            if len(self.replay) < learning_starts:
                continue
            self._losses.add(self.algorithm.update(self.replay.sample(batch_size, self.rng)))

    def episode_finished(self, record: EpisodeRecord) -> dict[str, Any]:
        self.episodes += 1
        return {
            "loss": self._losses.take(),
            "exploration": self.algorithm.exploration(),
            "learn_steps": self.algorithm.learn_steps,
            "replay_size": len(self.replay),
        }

    def forget(self, sim: str) -> None:
        self._pending.pop(sim, None)  # a half-written transition is never stored
        self._paths.pop(sim, None)
        if self._n_step is not None:
            self._n_step.forget(sim)

    def save(self, path: Path) -> None:
        """The model checkpoint `tether select` and `tether eval --checkpoint` read; the
        algorithm then remembers it for its greedy ensemble."""
        path.parent.mkdir(parents=True, exist_ok=True)
        save_checkpoint(path, {
            "algorithm_name": self.name,
            "algorithm": self.algorithm.state_dict(),
            "config": self.config_data,
            "episodes": self.episodes,
            "env_ticks": self.env_ticks,
            "provenance": provenance(self.config_data),
        })
        self.algorithm.checkpoint_saved()

    def state_dict(self) -> dict[str, Any]:
        """All the trainer holds but the replay memory (journalled apart): an exact resume,
        taken between ticks, when no transition is half-written for a lockstep simulator."""
        return {
            "algorithm": self.algorithm.state_dict(),
            "rng": self.rng.bit_generator.state,
            "episodes": self.episodes,
            "env_ticks": self.env_ticks,
            "update_credit": self._update_credit,
            "losses": [self._losses.total, self._losses.count],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.algorithm.load_state_dict(state["algorithm"])
        self.rng.bit_generator.state = state["rng"]
        self.episodes, self.env_ticks = int(state["episodes"]), int(state["env_ticks"])
        self._update_credit = float(state["update_credit"])
        self._losses.total, self._losses.count = float(state["losses"][0]), int(state["losses"][1])

    def _goal_distance(self, sim: str, step: Step) -> np.ndarray | None:
        """The cylinders' distances to their goals, where progress is rewarded: straight, or
        around the walls of each env's episode (listed on its FIRST Step)."""
        settings = self.algorithm.config
        if not settings.progress_reward_per_m:
            return None
        distance = goal_distance(step)
        if not settings.progress_around_walls:
            return distance
        paths = self._paths.setdefault(sim, {})
        first = np.flatnonzero(step.status == EnvStatus.FIRST)
        if len(first):  # walls are listed on FIRST Steps only
            ends = np.cumsum(step.wall_counts)
            for env in first:
                walls = step.walls[ends[env] - step.wall_counts[env]:ends[env]]
                paths[int(env)] = PathDistance(walls, step.goal[env], CYLINDER_RADIUS_M)
        for env in np.flatnonzero(step.status != EnvStatus.IDLE):
            path = paths.get(int(env))  # none for an episode begun before this learner started
            if path is not None:
                distance[env] = path(step.cylinder[env, :2])
        return distance

    def _store(self, sim: str, step: Step, starts: np.ndarray,
               goal_distance: np.ndarray | None) -> None:
        """Store the transitions that end in ``step``: envs that continued from the Step before
        (n-step ones, when ``n_step`` > 1, as they are completed)."""
        pending = self._pending.get(sim)
        if pending is None:
            return
        env_of_row = np.repeat(np.arange(len(step.status)), step.robots)
        now = CONTINUING[step.status][env_of_row].nonzero()[0]
        # A continuing env has the same robots at both ends: its row i is its row i before.
        env_of_row = env_of_row[now]
        before = now - starts[env_of_row] + pending.starts[env_of_row]
        valid = pending.alive[before] & step.alive[now]
        now, before, env_of_row = now[valid], before[valid], env_of_row[valid]
        rewards = step.reward[now]
        if pending.goal_distance is not None:
            rewards = rewards + progress_rewards(
                self.algorithm.config.progress_reward_per_m, pending.goal_distance[env_of_row],
                goal_distance[env_of_row])
        tick = Transitions(pending.obs[before], pending.actions[before], rewards, step.obs[now],
                           step.terminated[env_of_row], step.truncated[env_of_row])
        if self._n_step is not None:
            tick = self._n_step.add(sim, env_of_row, now - starts[env_of_row], tick)
        self.replay.add_batch(*tick)


def load_trained(path: str | Path, device: Device = "auto") -> Algorithm:
    """The algorithm saved by ``TrainingController.save`` (or exported from it by
    learner.export), ready to act greedily as it did then."""
    path = Path(path)
    payload = load_checkpoint(path)
    algorithm = algorithm_of(path, payload, device)
    if is_export(payload):
        load_export(path, payload, algorithm)
    else:
        algorithm.load_state_dict(payload["algorithm"])
    return algorithm
