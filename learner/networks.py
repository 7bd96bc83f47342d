"""The networks (docs/task.md, The learners) and the two ways a target network follows its online twin.

All take scaled observations (``learner.observation``). Hidden sizes are arguments so tests can
train small versions of the same architectures; the paper's sizes are the config defaults.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn
from torch.optim.adam import adam as functional_adam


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


class FusedAdam(torch.optim.Adam):
    """torch's ``Adam(fused=True)`` with a lean ``step`` and ``zero_grad``.

    At the DQN's sizes torch's ``Adam.step`` spends most of its time around the one fused
    kernel: its hook and profiler wrapper, option checks and state look-ups
    (bench/update_bench.py). Once the state exists and every parameter has a gradient, this step
    hands the same state tensors straight to torch's public functional ``adam(fused=True)``, the
    function torch's own step ends in; so results, ``state_dict`` and checkpoints are the stock
    optimiser's, bit for bit (tests/test_learner_networks.py). The first step, which creates the
    state, and a parameter without a gradient go the stock way. Step hooks are refused.
    """

    def __init__(self, params, lr: float) -> None:
        super().__init__(params, lr=lr, fused=True)
        if len(self.param_groups) != 1:
            raise ValueError("FusedAdam takes one parameter group")
        self._params: list[torch.Tensor] = self.param_groups[0]["params"]
        self.configured_lr = lr

    def set_step_size_fraction(self, fraction: float) -> None:
        """Steps from now on are ``fraction`` of the configured step size (a decay schedule)."""
        self.param_groups[0]["lr"] = self.configured_lr * fraction

    @torch.no_grad()
    def step(self, closure=None):  # noqa: ANN001, ANN201 - torch's signature
        params, state = self._params, self.state
        grads = [p.grad for p in params]
        if closure is not None or len(state) != len(params) or any(g is None for g in grads):
            return super().step(closure)
        group = self.param_groups[0]
        states = [state[p] for p in params]
        beta1, beta2 = group["betas"]
        functional_adam(params, grads, [s["exp_avg"] for s in states],
                        [s["exp_avg_sq"] for s in states], [], [s["step"] for s in states],
                        fused=True, amsgrad=False, beta1=beta1, beta2=beta2, lr=group["lr"],
                        weight_decay=0.0, eps=group["eps"], maximize=False)
        return None

    # torch wraps an optimiser class's step in its hook and profiler wrapper unless the step is
    # marked as wrapped (what it marks itself); were a torch to ignore the mark, the step would
    # only be wrapped again: slower, the same result.
    step.hooked = True  # type: ignore[attr-defined]

    def zero_grad(self, set_to_none: bool = True) -> None:
        if not set_to_none:
            super().zero_grad(set_to_none=False)
            return
        for p in self._params:
            p.grad = None

    def register_step_pre_hook(self, hook):  # noqa: ANN001, ANN201
        raise NotImplementedError("FusedAdam.step runs no hooks")

    register_step_post_hook = register_step_pre_hook


def adam(params, lr: float) -> FusedAdam:
    """The learners' Adam (FusedAdam). bench/update_bench.py times it against torch's
    ``Adam(fused=True)`` and plain ``Adam``; docs/performance.md has the figures."""
    return FusedAdam(params, lr)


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
