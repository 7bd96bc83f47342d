"""DQN and Double DQN (docs/task.md, The learners), one network shared by every robot.

DQN (Mnih et al. 2015): ε-greedy acting, replay, a target network copied every 1,000 learning
steps, target y = r + γ·max_a' Q_target(s', a'). Double DQN (van Hasselt et al. 2016) is the same
algorithm with ``double=True``: the online network picks a' and the target network values it,
y = r + γ·Q_target(s', argmax_a' Q(s', a')), which removes max's overestimation bias.

A time-out is not terminal (docs/task.md, The world): only ``terminated`` stops bootstrapping, unless
``terminal_on_timeout`` selects the original setup, which treated the time-out as terminal.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
import torch.nn.functional as F

from learner.ensemble import CheckpointEnsemble
from learner.networks import QNetwork, adam, hard_update
from learner.observation import TorchObservationScaler, scale_observations
from learner.replay import Batch, OffPolicySettings
from learner.spaces import DiscreteWheelActions
from protocol.messages import OBS_SIZE


@dataclass(frozen=True)
class DQNConfig(OffPolicySettings):
    """Hyperparameters of DQN / DDQN; the defaults are the paper's (docs/task.md, The learners)."""

    learning_rate: float = 1e-4
    """Adam step size."""
    epsilon_start: float = 1.0
    """Exploration probability before the first learning step."""
    epsilon_end: float = 0.01
    """Floor of the exploration probability."""
    epsilon_decay_per_step: float = 1e-6
    """Linear decrease of ε per learning step (reaches the floor after 990,000 steps)."""
    target_update_interval: int = 1000
    """Learning steps between hard copies of the online network into the target network."""
    double: bool = False
    """Double DQN: the online network picks the next action, the target network values it."""
    loss: Literal["huber", "mse"] = "huber"
    """TD loss; the paper names none. Huber (Mnih et al. 2015) bounds the gradient of the large
    early errors: returns approach -2/(1-γ) ≈ -67,000."""
    hidden_sizes: tuple[int, ...] = (64, 128)
    """Widths of the hidden layers, ReLU."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.epsilon_end <= self.epsilon_start <= 1.0:
            raise ValueError("need 0 <= epsilon_end <= epsilon_start <= 1")
        if self.target_update_interval < 1:
            raise ValueError("target_update_interval must be at least 1 learning step")


class DQN:
    """ε-greedy Q-learning over the 9 discrete wheel actions."""

    def __init__(self, config: DQNConfig, seed: int, device: torch.device) -> None:
        self.config = config
        self.device = device
        self.space = DiscreteWheelActions()
        init_seed, act_seed = np.random.SeedSequence(seed).generate_state(2)
        with torch.random.fork_rng(devices=[]):  # same weights for a seed on any device
            torch.manual_seed(int(init_seed))
            self.q = QNetwork(OBS_SIZE, config.hidden_sizes, self.space.n).to(device)
        self.q_target = copy.deepcopy(self.q)
        self.greedy = CheckpointEnsemble(self.q, config.greedy_ensemble)
        self.optimizer = adam(self.q.parameters(), config.learning_rate)
        self.scale = TorchObservationScaler(device)
        self.rng = np.random.default_rng(act_seed)
        self.learn_steps = 0

    def exploration(self) -> float:
        """Current ε: linear from epsilon_start by epsilon_decay_per_step, floored."""
        c = self.config
        return max(c.epsilon_end, c.epsilon_start - c.epsilon_decay_per_step * self.learn_steps)

    def act(self, obs_raw: np.ndarray, explore: bool) -> np.ndarray:
        """(B, 31) raw observations -> (B,) int64 actions; each robot explores on its own, and
        greedy actions come from the checkpoint ensemble (``greedy_ensemble``)."""
        obs = torch.from_numpy(scale_observations(obs_raw)).to(self.device)
        with torch.no_grad():  # forward, not __call__: no hooks here
            q = self.q.forward(obs) if explore else self.greedy.forward(obs)
            actions = q.argmax(dim=1).cpu().numpy()
        if explore:
            random_actions = self.rng.integers(0, self.space.n, size=len(actions))
            explores = self.rng.random(len(actions)) < self.exploration()
            actions = np.where(explores, random_actions, actions)
        return actions

    @torch.no_grad()
    def td_target(self, batch: Batch) -> torch.Tensor:
        """y = r + γ·V(s') where the step bootstraps, V from the target net (argmax from the
        online net when double)."""
        next_obs = self.scale(batch.next_obs)
        next_q = self.q_target.forward(next_obs)
        if self.config.double:
            next_actions = self.q(next_obs).argmax(dim=1, keepdim=True)
            next_value = next_q.gather(1, next_actions).squeeze(1)
        else:
            next_value = next_q.amax(dim=1)  # max without the argmax: 13 -> 8 µs
        bootstraps = batch.bootstraps(self.config.terminal_on_timeout)
        return (self.config.reward_scale * batch.rewards
                + self.config.bootstrap_discount * bootstraps * next_value)

    def update(self, batch: Batch) -> dict[str, float]:
        """One learning step on a replay batch; every target_update_interval-th copies the net."""
        batch = batch.to(self.device)
        target = self.td_target(batch)
        loss_fn = F.smooth_l1_loss if self.config.loss == "huber" else F.mse_loss
        q = self.q(self.scale(batch.obs)).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
        loss = loss_fn(q, target)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        self.learn_steps += 1
        if self.learn_steps % self.config.target_update_interval == 0:
            hard_update(self.q_target, self.q)
        return {"loss": loss.item(), "q_mean": q.mean().item(), "epsilon": self.exploration()}

    def checkpoint_saved(self) -> None:
        """Remember the network of the model checkpoint just written, for greedy actions."""
        self.greedy.remember()

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimiser, learning steps and the acting rng: an exact resume point."""
        return {
            "q": self.q.state_dict(),
            "q_target": self.q_target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "learn_steps": self.learn_steps,
            "rng": self.rng.bit_generator.state,
        } | self.greedy.state_entry()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.q.load_state_dict(state["q"])
        self.q_target.load_state_dict(state["q_target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.learn_steps = int(state["learn_steps"])
        self.rng.bit_generator.state = state["rng"]
        self.greedy.load_state_entry(state)
