"""A learning method that lives outside learner/: the module a test registers as a plug-in."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass(frozen=True)
class ToyConfig:
    """The toy's one setting."""

    action: int = 4
    """The discrete action every robot always takes."""
    greedy_only: bool = False
    """What the name ``toy-greedy`` fixes, to check defining settings reach a plug-in."""


class Toy:
    """Always the same action, and nothing learnt."""

    def __init__(self, config: ToyConfig, seed: int, device: torch.device) -> None:
        self.config, self.seed, self.device = config, seed, device
        self.learn_steps = 0

    def act(self, obs_raw: np.ndarray, explore: bool) -> np.ndarray:
        return np.full(len(obs_raw), self.config.action)
