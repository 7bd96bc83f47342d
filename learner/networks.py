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


class FusedAdam(torch.optim.Adam):
    """``torch.optim.Adam(fused=True)`` with a lean ``step`` and ``zero_grad``.

    At the DQN's sizes the stock step spends ~110 µs of its ~165 µs around the one fused kernel:
    the hook and profiler wrapper torch puts on every ``step`` (~45 µs), option checks, state
    look-ups and grouping the tensors by device and dtype; ``zero_grad`` takes ~25 µs. Per update
    of ~1.3 ms that is a tenth. Here a step with every gradient present calls the two kernels
    torch's ``_fused_adam`` calls, on the same state tensors, so results, ``state_dict`` and
    checkpoints are the stock optimiser's (tests/test_learner_networks.py checks bit for bit);
    the first step, which creates the state, and a parameter without a gradient go the stock way.
    The price of skipping the wrapper: step hooks are refused, and torch's profiler does not see
    an ``Optimizer.step`` record (its kernels it still does).
    """

    def __init__(self, params, lr: float) -> None:
        super().__init__(params, lr=lr, fused=True)
        if len(self.param_groups) != 1:
            raise ValueError("FusedAdam takes one parameter group")
        self._params: list[torch.Tensor] = self.param_groups[0]["params"]

    def step(self, closure=None):  # noqa: ANN001, ANN201 - torch's signature
        params, state = self._params, self.state
        grads = [p.grad for p in params]
        if closure is not None or len(state) != len(params) or any(g is None for g in grads):
            return super().step(closure)
        group = self.param_groups[0]
        states = [state[p] for p in params]
        steps = [s["step"] for s in states]
        beta1, beta2 = group["betas"]
        with torch.no_grad():
            torch._foreach_add_(steps, 1)
            torch._fused_adam_(
                params, grads, [s["exp_avg"] for s in states], [s["exp_avg_sq"] for s in states],
                [], steps, amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2,
                weight_decay=0.0, eps=group["eps"], maximize=False, grad_scale=None,
                found_inf=None)
        return None

    step.hooked = True  # type: ignore[attr-defined]  # keeps torch from wrapping it (see above)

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
    """Adam with the fused kernel: one pass over all parameters instead of several small ops per
    tensor. bench/update_bench.py: a DQN update takes 1.05 ms with FusedAdam, 1.23 with torch's
    Adam(fused=True), 1.57 with plain Adam; a TD3 one 11.1, 11.6 and 13.1 ms."""
    return FusedAdam(params, lr)


@torch.no_grad()
def hard_update(target: nn.Module, source: nn.Module) -> None:
    """Copy ``source``'s parameters into ``target`` (DQN: every 1,000 learning steps)."""
    torch._foreach_copy_(list(target.parameters()), list(source.parameters()))


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target ← (1 - τ)·target + τ·source, in place, one fused op over all parameters."""
    torch._foreach_lerp_(list(target.parameters()), list(source.parameters()), tau)
