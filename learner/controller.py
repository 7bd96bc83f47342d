"""What the server asks of whoever chooses the actions: a fixed policy or a training agent.

The server owns sockets, sessions and episodes; a controller owns the decisions. Keeping this
seam narrow lets the same server run a scripted policy, evaluate a checkpoint or train.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from learner.algorithms import Algorithm
from learner.policies import Policy
from learner.records import EpisodeRecord
from protocol.messages import Step


class Controller(Protocol):
    record_fields: tuple[str, ...]
    """Names of the extra fields ``episode_finished`` adds to each episode record."""

    def actions(self, sim: str, step: Step, acting: np.ndarray) -> np.ndarray:
        """Wheel-speed changes (R, 2) float32 cm/s for every robot row; ``acting`` marks the rows
        of running episodes (other rows are ignored by the simulator)."""
        ...

    def after_reply(self) -> None:
        """Runs after the answer is sent, while the simulator steps its physics."""
        ...

    def episode_finished(self, record: EpisodeRecord) -> dict[str, Any]:
        """An episode ended: returns extra fields for its record (e.g. loss, epsilon)."""
        ...

    def forget(self, sim: str) -> None:
        """The simulator left: drop whatever was kept for its unfinished episodes."""
        ...


class GreedyPolicy:
    """A trained algorithm acting greedily: no ε, no noise (the paper's test condition)."""

    def __init__(self, algorithm: Algorithm) -> None:
        self.algorithm = algorithm

    def wheel_deltas(self, obs: np.ndarray) -> np.ndarray:
        return self.algorithm.space.to_wheel_deltas(self.algorithm.act(obs, explore=False))


class PolicyController:
    """Acts with a fixed policy; learns nothing."""

    record_fields: tuple[str, ...] = ()

    def __init__(self, policy: Policy) -> None:
        self.policy = policy

    def actions(self, sim: str, step: Step, acting: np.ndarray) -> np.ndarray:
        actions = np.zeros((len(step.obs), 2), dtype=np.float32)
        if acting.any():
            actions[acting] = self.policy.wheel_deltas(step.obs[acting])
        return actions

    def after_reply(self) -> None:
        pass

    def episode_finished(self, record: EpisodeRecord) -> dict[str, Any]:
        return {}

    def forget(self, sim: str) -> None:
        pass
