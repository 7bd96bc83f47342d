"""The replay memory every robot's transitions go into (docs/task.md, The learners: one memory,
a shared network).

A preallocated numpy ring buffer: the newest transition overwrites the oldest once it is full.
It stores raw observations (scaling is the networks' business, see ``learner.observation``) and
the algorithm's own action (a discrete index or an unscaled continuous point), and it keeps
``terminated`` apart from ``truncated``: a time-out is not a terminal state (docs/task.md, The world), so the
target must still bootstrap from it (as SB3's timeout handling does).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch

from protocol.messages import OBS_SIZE


class Batch(NamedTuple):
    """A sample of transitions as tensors (CPU from ``sample``); row i of every field is one
    transition."""

    obs: torch.Tensor  # float32 (B, 31) raw observation
    actions: torch.Tensor  # int64 (B,) discrete index, or float32 (B, 2) point in [-1, 1]²
    rewards: torch.Tensor  # float32 (B,)
    next_obs: torch.Tensor  # float32 (B, 31) raw observation after the action
    terminated: torch.Tensor  # bool (B,) next_obs is terminal: do not bootstrap
    truncated: torch.Tensor  # bool (B,) the episode was cut by the time limit after this step

    def bootstraps(self, timeout_is_terminal: bool) -> torch.Tensor:
        """float32 (B,): 1 where the target bootstraps from next_obs, 0 at terminal states, and
        at time-outs too when ``timeout_is_terminal`` (the original setup's variant)."""
        stops = self.terminated | self.truncated if timeout_is_terminal else self.terminated
        return (~stops).float()

    def to(self, device: torch.device) -> Batch:
        """The same batch on ``device`` (no copy when it is already there)."""
        return Batch(*(t.to(device, non_blocking=True) for t in self))


_FIELDS = Batch._fields


@dataclass(frozen=True)
class OffPolicySettings:
    """What every learner that trains from this replay memory is configured with (docs/task.md, The learners);
    the algorithm configs extend it with their own hyperparameters."""

    gamma: float = 0.99997
    """Discount factor per tick (0.1 s)."""
    batch_size: int = 100
    """Transitions per learning step."""
    replay_capacity: int = 1_000_000
    """Transitions the replay memory holds."""
    learning_starts: int = 100
    """Transitions in memory before the first learning step; at least batch_size."""
    terminal_on_timeout: bool = False
    """Original setup: treat the time limit as terminal (no bootstrap from truncated steps)."""
    reward_scale: float = 1.0
    """Every reward is multiplied by this before it is learned from. A positive scale leaves the
    best policy as it is but puts the values in reach of Adam's steps: at the paper's reward
    (about -2 a tick) they are thousands for any long horizon."""
    progress_reward_per_m: float = 0.0
    """Added to every learned reward for each metre the cylinder came nearer the goal over the
    tick (learner.progress_reward): the paper's reward values the direction of a move, not its
    speed; 0 learns from the paper's reward alone."""
    progress_around_walls: bool = False
    """Measure that progress along the shortest way around the walls (the boxes of a gate)
    rather than the straight line (learner.path_distance), so that a detour to the opening is
    progress too."""
    n_step: int = 1
    """Ticks of real reward in every learning target before it bootstraps, then with γⁿ
    (learner.n_step); 1 is the one-tick target of the paper."""
    greedy_ensemble: int = 1
    """Greedy actions average the outputs (Q values, or the actor's actions) of the live network
    and of its copies at the last ``greedy_ensemble - 1`` model checkpoints (learner.ensemble);
    1 acts on the live network alone (the paper's). Exploring actions, and so training, do not
    change."""

    def __post_init__(self) -> None:
        if not self.reward_scale > 0.0:
            raise ValueError(f"reward_scale must be positive, got {self.reward_scale}")
        if self.progress_reward_per_m < 0.0:
            raise ValueError("progress_reward_per_m must be 0 (off) or more, "
                             f"got {self.progress_reward_per_m}")
        if self.progress_around_walls and not self.progress_reward_per_m:
            raise ValueError("progress_around_walls measures the progress reward: it needs "
                             "progress_reward_per_m > 0")
        if self.n_step < 1:
            raise ValueError(f"n_step must be at least 1 (one tick), got {self.n_step}")
        if self.greedy_ensemble < 1:
            raise ValueError("greedy_ensemble must be at least 1 (the live network), "
                             f"got {self.greedy_ensemble}")
        if self.learning_starts < self.batch_size:
            raise ValueError(f"learning_starts ({self.learning_starts}) must be at least "
                             f"batch_size ({self.batch_size})")

    @property
    def bootstrap_discount(self) -> float:
        """What a target's bootstrap is discounted by: γ per tick over its ``n_step`` ticks."""
        return self.gamma ** self.n_step


class ReplayBuffer:
    """Ring buffer of ``capacity`` transitions with vectorised batch insertion."""

    def __init__(
        self,
        capacity: int,
        action_shape: tuple[int, ...],
        action_dtype: type[np.generic],
        obs_size: int = OBS_SIZE,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"replay capacity must be at least 1, got {capacity}")
        self.capacity = capacity
        self.obs = np.zeros((capacity, obs_size), dtype=np.float32)
        self.actions = np.zeros((capacity, *action_shape), dtype=action_dtype)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_size), dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=bool)
        self.truncated = np.zeros(capacity, dtype=bool)
        self._next = 0  # slot the next transition goes into
        self._size = 0
        self.added = 0
        """Transitions added since the memory was made: the position in the all-time sequence."""

    def __len__(self) -> int:
        return self._size

    def add_batch(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
    ) -> None:
        """Append n transitions (row i of every array is one), wrapping around in one call."""
        arrays = dict(zip(_FIELDS, (obs, actions, rewards, next_obs, terminated, truncated),
                          strict=True))
        n = len(obs)
        for name, values in arrays.items():
            store = getattr(self, name)
            if np.shape(values) != (n, *store.shape[1:]):
                raise ValueError(f"{name}: expected shape {(n, *store.shape[1:])}, "
                                 f"got {np.shape(values)}")
        self.added += n
        if n > self.capacity:  # only the newest `capacity` rows survive, in the slots
            skipped = n - self.capacity  # they would have had after adding one by one
            arrays = {name: values[skipped:] for name, values in arrays.items()}
            self._next = (self._next + skipped) % self.capacity
            n = self.capacity
        head = min(n, self.capacity - self._next)  # rows that fit before the end
        for name, values in arrays.items():
            store = getattr(self, name)
            store[self._next : self._next + head] = values[:head]
            store[: n - head] = values[head:]
        self._next = (self._next + n) % self.capacity
        self._size = min(self._size + n, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement from the caller's rng."""
        if self._size == 0:
            raise ValueError("cannot sample from an empty replay memory")
        index = rng.integers(0, self._size, size=batch_size)
        return Batch(*(torch.from_numpy(getattr(self, name)[index]) for name in _FIELDS))

    def newest(self, count: int) -> dict[str, np.ndarray]:
        """Copies of the newest ``count`` transitions, oldest first (a journal chunk)."""
        if not 0 <= count <= self._size:
            raise ValueError(f"the memory holds {self._size} transitions, not {count}")
        slots = (self._next - count + np.arange(count)) % self.capacity
        return {name: getattr(self, name)[slots] for name in _FIELDS}

    def restore_rows(self, first: int, rows: dict[str, np.ndarray]) -> None:
        """Put back transitions ``first`` … ``first + n - 1`` of the all-time sequence, in the
        slots they had; call it for every saved chunk in order to rebuild the memory exactly."""
        n = len(rows["obs"])
        for name in _FIELDS:
            store, values = getattr(self, name), np.asarray(rows[name])
            if values.shape != (n, *store.shape[1:]) or values.dtype != store.dtype:
                raise ValueError(f"replay rows {name}: expected {store.dtype} "
                                 f"{(n, *store.shape[1:])}, got {values.dtype} {values.shape}")
            store[(first + np.arange(n)) % self.capacity] = values
        self.added = first + n
        self._next = self.added % self.capacity
        self._size = min(self.added, self.capacity)
