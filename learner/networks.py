"""The networks (docs/task.md, The learners) and the two ways a target network follows its online twin.

All take scaled observations (``learner.observation``). Hidden sizes are arguments so tests can
train small versions of the same architectures; the paper's sizes are the config defaults.
"""

from __future__ import annotations

import math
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


class FlatAdam(torch.optim.Adam):
    """Adam whose parameters, gradient and moments are each one flat tensor, so that a step is
    six tensor ops whatever the number of layers.

    At the DQN's sizes torch's own ``Adam.step`` spends most of its time around the arithmetic
    (its hook and profiler wrapper, option checks, per-tensor state, grouping tensors by device
    and dtype): bench/update_bench.py. Here the parameters are made views of one buffer
    (``Tensor.set_``), so modules, ``state_dict`` and ``load_state_dict`` see them as before;
    each step gathers the gradients with one ``torch.cat`` and updates the buffer in place. The
    state is kept in torch's Adam layout (per-parameter views of the flat moments), so
    ``state_dict`` and checkpoints are Adam's and a state saved by torch's Adam loads. The
    update is Adam's (eps added to the bias-corrected root, as torch does), rounded by other
    kernels than torch's: not bit for bit the same, but deterministic. It takes one parameter
    group, no closure and no hooks, and every parameter needs a gradient at every step.
    """

    ALIGN = 16
    """Each parameter starts on a multiple of 16 elements (64 bytes of float32), as a tensor of
    its own does; the zeros between them stay zero. A TD3 critic whose weights were one float
    off that took 6 % longer forward and backward."""

    def __init__(self, params, lr: float) -> None:
        super().__init__(params, lr=lr)
        if len(self.param_groups) != 1:
            raise ValueError("FlatAdam takes one parameter group")
        self._params: list[torch.Tensor] = self.param_groups[0]["params"]
        self._starts, end = [], 0
        for p in self._params:
            self._starts.append(end)
            end = -(-(end + p.numel()) // self.ALIGN) * self.ALIGN
        self._flat = torch.zeros(end)
        # the zeros after each parameter, for gathering the gradients into the flat layout
        self._gaps = [torch.zeros(stop - start - p.numel()) for p, start, stop
                      in zip(self._params, self._starts, [*self._starts[1:], end], strict=True)]
        with torch.no_grad():
            for p, view in zip(self._params, self._views(self._flat), strict=True):
                view.copy_(p)
                p.set_(view)
        self._grad = torch.zeros_like(self._flat)
        self._denom = torch.empty_like(self._flat)
        self._exp_avg = torch.zeros_like(self._flat)
        self._exp_avg_sq = torch.zeros_like(self._flat)
        self._steps = torch.zeros(len(self._params))  # torch's per-parameter float32 "step"
        self._point_state()

    def _views(self, flat: torch.Tensor) -> list[torch.Tensor]:
        """Each parameter's part of a flat tensor, in its shape."""
        return [flat[start:start + p.numel()].view_as(p)
                for p, start in zip(self._params, self._starts, strict=True)]

    def _point_state(self) -> None:
        """Make each parameter's Adam state views of the flat moments and steps."""
        moments = zip(self._views(self._exp_avg), self._views(self._exp_avg_sq), strict=True)
        for i, (p, (exp_avg, exp_avg_sq)) in enumerate(zip(self._params, moments, strict=True)):
            self.state[p] = {"step": self._steps[i], "exp_avg": exp_avg, "exp_avg_sq": exp_avg_sq}

    @torch.no_grad()
    def step(self, closure=None):  # noqa: ANN001, ANN201 - torch's signature
        if closure is not None:
            raise ValueError("FlatAdam.step takes no closure")
        grads = [p.grad for p in self._params]
        if any(g is None for g in grads):
            raise ValueError("FlatAdam.step needs a gradient for every parameter")
        torch.cat([part for g, gap in zip(grads, self._gaps, strict=True)
                   for part in (g.reshape(-1), gap)], out=self._grad)
        self._steps.add_(1)
        t = self._steps[0].item()
        group = self.param_groups[0]
        beta1, beta2 = group["betas"]
        root_bias2 = math.sqrt(1 - beta2**t)
        self._exp_avg.lerp_(self._grad, 1 - beta1)
        self._exp_avg_sq.mul_(beta2).addcmul_(self._grad, self._grad, value=1 - beta2)
        # lr/(1-β1^t) · m / (sqrt(v)/sqrt(1-β2^t) + eps), with the root's divide folded in
        torch.sqrt(self._exp_avg_sq, out=self._denom).add_(group["eps"] * root_bias2)
        self._flat.addcdiv_(self._exp_avg, self._denom, value=-group["lr"] * root_bias2 / (1 - beta1**t))
        return None

    # torch wraps an optimiser class's step in its hook and profiler wrapper unless the step is
    # marked as wrapped (what it marks itself); were a torch to ignore the mark, the step would
    # only be wrapped again: slower, the same result.
    step.hooked = True  # type: ignore[attr-defined]

    def zero_grad(self, set_to_none: bool = True) -> None:
        """Drop the gradients (``set_to_none=False`` is refused: the next backward makes new ones)."""
        if not set_to_none:
            raise ValueError("FlatAdam.zero_grad only sets gradients to None")
        for p in self._params:
            p.grad = None

    def load_state_dict(self, state_dict: dict) -> None:
        """torch's Adam ``load_state_dict``, then the loaded state copied into the flat tensors
        (an Adam state of other layouts, e.g. a per-parameter ``step`` of any value, too)."""
        super().load_state_dict(state_dict)
        with torch.no_grad():
            for i, p in enumerate(self._params):
                loaded = self.state[p]
                if set(loaded) != {"step", "exp_avg", "exp_avg_sq"}:
                    raise ValueError(f"not a state of this Adam: parameter {i} has {sorted(loaded)}")
                self._steps[i].copy_(loaded["step"])
            if not torch.all(self._steps == self._steps[0]):
                raise ValueError("not a state of this Adam: its parameters took different step counts")
            for name, flat in (("exp_avg", self._exp_avg), ("exp_avg_sq", self._exp_avg_sq)):
                for p, view in zip(self._params, self._views(flat), strict=True):
                    view.copy_(self.state[p][name])
        self._point_state()

    def register_step_pre_hook(self, hook):  # noqa: ANN001, ANN201
        raise NotImplementedError("FlatAdam.step runs no hooks")

    register_step_post_hook = register_step_pre_hook


def adam(params, lr: float) -> FlatAdam:
    """The learners' Adam (FlatAdam). bench/update_bench.py times it against torch's
    ``Adam(fused=True)`` and plain ``Adam``; docs/performance.md has the figures."""
    return FlatAdam(params, lr)


@torch.no_grad()
def hard_update(target: nn.Module, source: nn.Module) -> None:
    """Copy ``source``'s parameters into ``target`` (DQN: every 1,000 learning steps)."""
    for t, s in zip(target.parameters(), source.parameters(), strict=True):
        t.copy_(s)


@torch.no_grad()
def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target ← (1 - τ)·target + τ·source, in place, one ``lerp_`` per parameter tensor."""
    for t, s in zip(target.parameters(), source.parameters(), strict=True):
        t.lerp_(s, tau)
