"""The networks (docs/task.md, The learners) and the two ways a target network follows its online twin.

All take scaled observations (``learner.observation``). Hidden sizes are arguments so tests can
train small versions of the same architectures; the paper's sizes are the config defaults.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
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


def mlp_forward(net: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """``net(x)`` for an ``mlp``, op for op the same (so bit for bit), without nn.Module's calls.

    Calling each layer as a module, and even reading ``layer.weight`` through nn.Module's
    ``__getattr__``, costs more than the arithmetic of a 4-row DQN forward: 80 µs against 51 here
    (bench/update_bench.py). The layers' own ``_parameters`` are read on every call, so a
    ``load_state_dict`` or ``.to()`` is always seen."""
    for layer in net._modules.values():
        params = layer._parameters
        x = F.linear(x, params["weight"], params["bias"]) if params else torch.relu(x)
    return x


class QNetwork(nn.Module):
    """obs -> one value per discrete action (DQN: 31 → 64 → 128 → 9)."""

    def __init__(self, obs_size: int, hidden_sizes: Sequence[int], n_actions: int) -> None:
        super().__init__()
        self.net = mlp(obs_size, hidden_sizes, n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return mlp_forward(self.net, obs)


class Actor(nn.Module):
    """obs -> action in [-1, 1]^n (DDPG/TD3: 31 → 400 → 300 → 2, tanh out)."""

    def __init__(self, obs_size: int, hidden_sizes: Sequence[int], action_size: int) -> None:
        super().__init__()
        self.net = mlp(obs_size, hidden_sizes, action_size)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(mlp_forward(self.net, obs))


class Critic(nn.Module):
    """(obs, action) -> Q value, shape (B,) (DDPG/TD3: 31+2 → 400 → 300 → 1)."""

    def __init__(self, obs_size: int, hidden_sizes: Sequence[int], action_size: int) -> None:
        super().__init__()
        self.net = mlp(obs_size + action_size, hidden_sizes, 1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return mlp_forward(self.net, torch.cat([obs, action], dim=1)).squeeze(1)


def adam(params, lr: float) -> torch.optim.Adam:
    """The learners' Adam: torch's fused one, one kernel over all the parameters
    (bench/update_bench.py times it against the plain one)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


@torch.no_grad()
def hard_update(target: nn.Module, source: nn.Module) -> None:
    """Copy ``source``'s parameters into ``target`` (DQN: every 1,000 learning steps)."""
    for t, s in zip(target.parameters(), source.parameters(), strict=True):
        t.copy_(s)


@torch.no_grad()
def polyak_update(target: Sequence[torch.Tensor], source: Sequence[torch.Tensor], tau: float) -> None:
    """target ← (1 - τ)·target + τ·source, in place, one ``lerp_`` per parameter tensor. It takes
    parameter lists, made once, because walking a module for them costs more than the lerps
    of small networks."""
    for t, s in zip(target, source, strict=True):
        t.lerp_(s, tau)


def set_requires_grad(parameters: Sequence[torch.Tensor], requires_grad: bool) -> None:
    """``Module.requires_grad_`` over a parameter list made once (see ``polyak_update``)."""
    for parameter in parameters:
        parameter.requires_grad_(requires_grad)
