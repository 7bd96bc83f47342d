"""The networks of SPEC §2 and the two ways a target network follows its online twin.

All take scaled observations (``learner.observation``). Hidden sizes are arguments so tests can
train small versions of the same architectures; the paper's sizes are the config defaults.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


def mlp(in_size: int, hidden_sizes: Sequence[int], out_size: int) -> nn.Sequential:
    """Linear layers with ReLU between them and none after the last."""
    sizes = [in_size, *hidden_sizes, out_size]
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        if i:
            layers.append(nn.ReLU())
        layers.append(nn.Linear(a, b))
    return nn.Sequential(*layers)


class QNetwork(nn.Module):
    """obs -> one value per discrete action (DQN: 31 → 64 → 128 → 9)."""

    def __init__(self, obs_size: int, hidden_sizes: Sequence[int], n_actions: int) -> None:
        super().__init__()
        self.net = mlp(obs_size, hidden_sizes, n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class Actor(nn.Module):
    """obs -> action in [-1, 1]^n (DDPG/TD3: 31 → 400 → 300 → 2, tanh out)."""

    def __init__(self, obs_size: int, hidden_sizes: Sequence[int], action_size: int) -> None:
        super().__init__()
        self.net = mlp(obs_size, hidden_sizes, action_size)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs))


class Critic(nn.Module):
    """(obs, action) -> Q value, shape (B,) (DDPG/TD3: 31+2 → 400 → 300 → 1)."""

    def __init__(self, obs_size: int, hidden_sizes: Sequence[int], action_size: int) -> None:
        super().__init__()
        self.net = mlp(obs_size + action_size, hidden_sizes, 1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs, action], dim=1)).squeeze(1)


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel: one pass over all parameters instead of several small ops per
    tensor. bench/update_bench.py: plain Adam costs 1.27x per DQN update, 1.13x per TD3 one."""
    return torch.optim.Adam(params, lr=lr, fused=True)


@torch.no_grad()
def hard_update(target: nn.Module, source: nn.Module) -> None:
    """Copy ``source``'s parameters into ``target`` (DQN: every 1,000 learning steps)."""
    torch._foreach_copy_(list(target.parameters()), list(source.parameters()))


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target ← (1 - τ)·target + τ·source, in place, one fused op over all parameters."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
