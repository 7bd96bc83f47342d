"""n-step returns: each stored transition carries the discounted rewards of the next n ticks.

With γ 0.99 a one-tick target sees an episode's end only through a long chain of bootstraps,
each one a network's guess; an n-step target (Sutton 1988; Rainbow, Hessel et al. 2018, uses
n = 3) takes n real rewards before it bootstraps, from the observation n ticks on, with γⁿ
(``OffPolicySettings.bootstrap_discount``). The returns are made as the transitions arrive,
per robot: a window of its last n − 1 transitions, emptied when its chain breaks (the robot
failed, or the episode ended). At a terminal state the window's shorter returns are stored too, since none of
them bootstraps; at a time-out they are dropped (their bootstrap would need a discount of
their own), unless a time-out is terminal (``terminal_on_timeout``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


class Transitions(NamedTuple):
    """A batch of transitions, row i of every array one, as the replay memory takes them."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray

    def rows(self, index: np.ndarray) -> Transitions:
        return Transitions(*(field[index] for field in self))

    @classmethod
    def join(cls, parts: list[Transitions]) -> Transitions:
        return cls(*(np.concatenate(fields) for fields in zip(*parts, strict=True)))


@dataclass
class _Windows:
    """One simulator's windows, on a grid of (env, robot in env); ``length`` 0 is empty."""

    obs: np.ndarray  # (E, R, n, obs)
    actions: np.ndarray  # (E, R, n, *action)
    rewards: np.ndarray  # (E, R, n)
    length: np.ndarray  # (E, R)

    @classmethod
    def empty(cls, envs: int, robots: int, n: int, like: Transitions) -> _Windows:
        def grid(field: np.ndarray, *shape: int) -> np.ndarray:
            return np.zeros((envs, robots, *shape, *field.shape[1:]), dtype=field.dtype)

        return cls(grid(like.obs, n), grid(like.actions, n), grid(like.rewards, n),
                   np.zeros((envs, robots), dtype=np.int64))

    def grown_to(self, envs: int, robots: int) -> _Windows:
        """The same windows on a grid of at least (envs, robots)."""
        envs, robots = max(envs, self.length.shape[0]), max(robots, self.length.shape[1])
        if (envs, robots) == self.length.shape:
            return self

        def grown(field: np.ndarray) -> np.ndarray:
            out = np.zeros((envs, robots, *field.shape[2:]), dtype=field.dtype)
            out[: field.shape[0], : field.shape[1]] = field
            return out

        return _Windows(grown(self.obs), grown(self.actions), grown(self.rewards),
                        grown(self.length))


class NStepReturns:
    """Turns each simulator's one-tick transitions into n-step ones, as they arrive."""

    def __init__(self, n: int, gamma: float, timeout_is_terminal: bool) -> None:
        if n < 2:
            raise ValueError(f"n-step returns need n >= 2, got {n}")
        self.n = n
        self.powers = (gamma ** np.arange(n)).astype(np.float32)
        self.timeout_is_terminal = timeout_is_terminal
        self._windows: dict[str, _Windows] = {}

    def add(self, sim: str, env: np.ndarray, robot: np.ndarray,
            tick: Transitions) -> Transitions:
        """Take the one-tick transitions of one Step of ``sim`` (row i: robot ``robot[i]`` of
        env ``env[i]``) and return the n-step transitions they complete. A robot of ``sim``
        without a transition in this Step starts its window again."""
        windows = self._windows.get(sim)
        if windows is None:
            windows = _Windows.empty(0, 0, self.n, tick)
        windows = self._windows[sim] = windows.grown_to(
            int(env.max(initial=-1)) + 1, int(robot.max(initial=-1)) + 1)
        arrived = np.zeros(windows.length.shape, dtype=bool)
        arrived[env, robot] = True
        windows.length[~arrived] = 0

        slot = windows.length[env, robot]
        windows.obs[env, robot, slot] = tick.obs
        windows.actions[env, robot, slot] = tick.actions
        windows.rewards[env, robot, slot] = tick.rewards
        windows.length[env, robot] = slot + 1
        parts = []

        full = slot + 1 == self.n
        if full.any():
            e, r = env[full], robot[full]
            parts.append(tick.rows(full)._replace(
                obs=windows.obs[e, r, 0], actions=windows.actions[e, r, 0],
                rewards=windows.rewards[e, r] @ self.powers))
            for field in (windows.obs, windows.actions, windows.rewards):
                field[e, r, :-1] = field[e, r, 1:]
            windows.length[e, r] = self.n - 1

        ends = tick.terminated | tick.truncated
        flushes = tick.terminated | (tick.truncated & self.timeout_is_terminal)
        for start in range(self.n - 1):
            rows = flushes & (windows.length[env, robot] > start)
            if rows.any():
                parts.append(self._suffix(windows, env[rows], robot[rows], start, tick.rows(rows)))
        windows.length[env[ends], robot[ends]] = 0

        if not parts:
            return tick.rows(np.zeros(len(env), dtype=bool))
        return Transitions.join(parts)

    def forget(self, sim: str) -> None:
        """``sim`` left: its windows are never completed."""
        self._windows.pop(sim, None)

    def _suffix(self, windows: _Windows, env: np.ndarray, robot: np.ndarray, start: int,
                end: Transitions) -> Transitions:
        """The returns from window slot ``start`` to the end of each window, which ``end``
        (an episode's last tick) closes."""
        length = windows.length[env, robot]
        rewards = windows.rewards[env, robot, start:]
        kept = np.arange(start, self.n) < length[:, None]
        returns = np.where(kept, rewards, 0.0).astype(np.float32) @ self.powers[: self.n - start]
        return end._replace(obs=windows.obs[env, robot, start],
                            actions=windows.actions[env, robot, start], rewards=returns)
