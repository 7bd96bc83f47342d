"""A network and frozen copies of it from its last few ``remember`` calls, averaged.

Its first use is greedy actions from the last few model checkpoints: a fast run's checkpoints
can fail on validation while the training episodes around them succeed (docs/training.md, A
greedy ensemble of checkpoints), since a snapshot of a network that moves thousands of learning
steps an episode is one sample of a moving policy, and averaging the outputs of the live network
and of its copies at the last ``size - 1`` checkpoints acts on what those snapshots agree on.
Only greedy actions use that ensemble; exploring actions, and so training, do not.
"""

from __future__ import annotations

import copy
from collections import deque
from typing import Any

import torch


class CheckpointEnsemble:
    """``network`` and frozen copies of it taken at its last ``size - 1`` ``remember`` calls (the
    model checkpoints)."""

    KEY = "greedy_ensemble"
    """The name of the copies' entry in an algorithm's state."""

    def __init__(self, network: torch.nn.Module, size: int) -> None:
        self.network = network
        self.members: deque[torch.nn.Module] = deque(maxlen=size - 1)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        """The mean output of the live network and the remembered copies (the live network's
        own, untouched, when there are none: every greedy action of a run without the key)."""
        live = self.network.forward(*inputs)
        if not self.members:
            return live
        return torch.stack([live, *(member.forward(*inputs) for member in self.members)]).mean(dim=0)

    def remember(self) -> None:
        """Keep a copy of the live network as it is now, dropping the oldest beyond ``size - 1``."""
        if self.members.maxlen:
            self.members.append(self._frozen_copy())

    def state_entry(self) -> dict[str, Any]:
        """The copies, as the ``KEY`` entry of an algorithm's state; none when off."""
        if not self.members.maxlen:
            return {}
        return {self.KEY: [member.state_dict() for member in self.members]}

    def load_state_entry(self, algorithm_state: dict[str, Any]) -> None:
        """Restore the copies from an algorithm's state written by ``state_entry``."""
        if not self.members.maxlen:
            return
        self.members.clear()
        for weights in algorithm_state[self.KEY]:
            member = self._frozen_copy()
            member.load_state_dict(weights)
            self.members.append(member)

    def _frozen_copy(self) -> torch.nn.Module:
        member = copy.deepcopy(self.network)
        for parameter in member.parameters():
            parameter.grad = None
            parameter.requires_grad_(False)
        return member

