"""TD3 and DDPG (docs/task.md, The learners), one actor and its critics shared by every robot.

TD3 (Fujimoto et al. 2018) fixes DDPG's overestimation with three changes, each a setting here:
  1. clipped double Q: the target takes the min of ``n_critics=2`` target critics;
  2. target policy smoothing: the target action gets Gaussian noise ``target_noise`` clipped at
     ``target_noise_clip`` before it is valued;
  3. delayed policy updates: the actor and all targets move every ``policy_delay`` critic steps.
DDPG (Lillicrap et al. 2016) is the same update with ``n_critics=1, target_noise=0,
policy_delay=1`` (its registration, learner.registry), as SB3 builds it.

Actions live in the actor's range [-1, 1]² and noise scales are fractions of that (as Fujimoto's
``max_action * noise``); ``ContinuousWheelActions`` turns them into cm/s. A time-out is not terminal
(docs/task.md, The world) unless ``terminal_on_timeout`` selects the original setup.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import torch
import torch.nn.functional as F

from learner.ensemble import CheckpointEnsemble
from learner.networks import Actor, Critic, adam, polyak_update, set_requires_grad
from learner.observation import TorchObservationScaler, scale_observations
from learner.replay import Batch, OffPolicySettings
from learner.spaces import CONTINUOUS_SCALE_CM_S, ActionScale, ContinuousWheelActions
from protocol.messages import OBS_SIZE

ACTION_SIZE = 2
LEARNING_RATES = {"paper": (1e-4, 1e-4), "td3": (1e-3, 1e-3), "ddpg": (1e-4, 1e-3)}
"""(actor, critic) Adam step sizes: the study's, the TD3 paper's own (Fujimoto et al. 2018), and
the DDPG paper's (Lillicrap et al. 2016), whose critic learns ten times faster than its actor."""


@dataclass(frozen=True)
class TD3Config(OffPolicySettings):
    """Hyperparameters of TD3 / DDPG; the defaults are the paper's TD3 (docs/task.md, The learners)."""

    learning_rates: Literal["paper", "td3", "ddpg"] | tuple[float, float] = "paper"
    """Adam step sizes: paper 1e-4 for actor and critic; td3 the TD3 paper's 1e-3 for both;
    ddpg the DDPG paper's 1e-4 for the actor and 1e-3 for the critic; or [actor, critic]."""
    exploration_noise: float = 0.1
    """Std of the Gaussian acting noise, in actor units (fraction of the action range ±1)."""
    random_action_steps: int = 0
    """Exploring actions are uniform over [-1, 1]² until this many learning steps (the TD3
    paper's initial random policy, counted in learning steps as DQN's ε is), so that the
    critic first learns from every kind of move; 0: the actor acts from the start."""
    target_noise: float = 0.2
    """Std of the target smoothing noise, actor units; 0 turns smoothing off (DDPG)."""
    target_noise_clip: float = 0.5
    """The smoothing noise is clipped to ±this, actor units."""
    policy_delay: int = 2
    """Critic steps per actor step; the targets move with the actor."""
    tau: float = 0.005
    """Polyak step of the target networks toward the online ones."""
    n_critics: int = 2
    """Critics whose minimum is the target: 2 for TD3, 1 for DDPG."""
    action_scale: ActionScale = "paper"
    """Wheel change per unit action: paper ±0.1 cm/s, original ±1 cm/s."""
    actor_hidden_sizes: tuple[int, ...] = (400, 300)
    """Widths of the actor's hidden layers, ReLU."""
    critic_hidden_sizes: tuple[int, ...] = (400, 300)
    """Widths of each critic's hidden layers, ReLU."""

    @property
    def actor_critic_rates(self) -> tuple[float, float]:
        """``learning_rates`` as (actor, critic) step sizes, a name looked up."""
        rates = self.learning_rates
        return rates if isinstance(rates, tuple) else LEARNING_RATES[rates]

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_critics < 1 or self.policy_delay < 1:
            raise ValueError("n_critics and policy_delay must be at least 1")
        if min(self.exploration_noise, self.target_noise, self.target_noise_clip) < 0.0:
            raise ValueError("noise scales must not be negative")
        if self.random_action_steps < 0:
            raise ValueError(f"random_action_steps must be >= 0, got {self.random_action_steps}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau}")
        if not min(self.actor_critic_rates) > 0.0:
            raise ValueError("learning_rates [actor, critic] must be positive, "
                             f"got {list(self.actor_critic_rates)}")


class TD3:
    """Deterministic actor-critic over continuous wheel changes (TD3, or DDPG by settings)."""

    def __init__(self, config: TD3Config, seed: int, device: torch.device) -> None:
        self.config = config
        self.device = device
        self.space = ContinuousWheelActions(CONTINUOUS_SCALE_CM_S[config.action_scale])
        init_seed, act_seed, noise_seed = np.random.SeedSequence(seed).generate_state(3)
        with torch.random.fork_rng(devices=[]):  # same weights for a seed on any device
            torch.manual_seed(int(init_seed))
            self.actor = Actor(OBS_SIZE, config.actor_hidden_sizes, ACTION_SIZE).to(device)
            self.critics = torch.nn.ModuleList(
                Critic(OBS_SIZE, config.critic_hidden_sizes, ACTION_SIZE).to(device)
                for _ in range(config.n_critics)
            )
        self.actor_target = copy.deepcopy(self.actor)
        self.critics_target = copy.deepcopy(self.critics)
        self.greedy = CheckpointEnsemble(self.actor, config.greedy_ensemble)
        self.critic_parameters = list(self.critics.parameters())
        self.polyak_pairs = [(list(target.parameters()), list(online.parameters())) for target, online
                             in ((self.actor_target, self.actor), (self.critics_target, self.critics))]
        actor_lr, critic_lr = config.actor_critic_rates
        self.actor_optimizer = adam(self.actor.parameters(), actor_lr)
        self.critic_optimizer = adam(self.critics.parameters(), critic_lr)
        self.scale = TorchObservationScaler(device)
        self.rng = np.random.default_rng(act_seed)
        self.noise_generator = torch.Generator(device).manual_seed(int(noise_seed))
        self.learn_steps = 0

    def exploration(self) -> float:
        """Std of the acting noise (constant), actor units."""
        return self.config.exploration_noise

    def act(self, obs_raw: np.ndarray, explore: bool) -> np.ndarray:
        """(B, 31) raw observations -> (B, 2) float32 actions in [-1, 1]; noise-free unless
        exploring, uniform while exploring before ``random_action_steps``."""
        if explore and self.learn_steps < self.config.random_action_steps:
            return self.rng.uniform(-1.0, 1.0, (len(obs_raw), ACTION_SIZE)).astype(np.float32)
        obs = torch.from_numpy(scale_observations(obs_raw)).to(self.device)
        with torch.no_grad():  # forward, not __call__: no hooks here (as DQN.act)
            actions = (self.actor if explore else self.greedy).forward(obs).cpu().numpy()
        if explore:
            noise = self.rng.normal(0.0, self.config.exploration_noise, actions.shape)
            actions = np.clip(actions + noise, -1.0, 1.0).astype(np.float32)
        return actions

    @torch.no_grad()
    def smoothed_target_actions(self, next_obs: torch.Tensor) -> torch.Tensor:
        """Target actor's action at scaled ``next_obs`` plus clipped noise, kept in [-1, 1]."""
        actions = self.actor_target(next_obs)
        if self.config.target_noise == 0.0:
            return actions
        noise = torch.randn(actions.shape, generator=self.noise_generator, device=self.device)
        clip = self.config.target_noise_clip
        noise = (noise * self.config.target_noise).clamp(-clip, clip)
        return (actions + noise).clamp(-1.0, 1.0)

    @torch.no_grad()
    def td_target(self, batch: Batch) -> torch.Tensor:
        """y = r + γ·min_i Q_target_i(s', ã') where the step bootstraps, ã' the smoothed
        target action."""
        next_obs = self.scale(batch.next_obs)
        next_actions = self.smoothed_target_actions(next_obs)
        next_q = torch.stack([critic(next_obs, next_actions) for critic in self.critics_target])
        bootstraps = batch.bootstraps(self.config.terminal_on_timeout)
        return (self.config.reward_scale * batch.rewards
                + self.config.bootstrap_discount * bootstraps * next_q.min(dim=0).values)

    def update(self, batch: Batch) -> dict[str, float]:
        """One critic step; every policy_delay-th also an actor step and a target move.
        ``actor_loss`` is reported only on the steps that compute it."""
        batch = batch.to(self.device)
        obs = self.scale(batch.obs)
        target = self.td_target(batch)
        qs = [critic(obs, batch.actions) for critic in self.critics]
        critic_loss = sum(F.mse_loss(q, target) for q in qs)

        self.critic_optimizer.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_optimizer.step()
        self.learn_steps += 1
        info = {"critic_loss": critic_loss.item(), "q_mean": qs[0].mean().item()}

        if self.learn_steps % self.config.policy_delay == 0:
            # Hold the critics still: autograd then skips their weight gradients, which the
            # actor step never uses (~3 % of a TD3 update measured at the paper's sizes).
            set_requires_grad(self.critic_parameters, False)
            actor_loss = -self.critics[0](obs, self.actor(obs)).mean()
            set_requires_grad(self.critic_parameters, True)
            self.actor_optimizer.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_optimizer.step()
            for target, online in self.polyak_pairs:
                polyak_update(target, online, self.config.tau)
            info["actor_loss"] = actor_loss.item()
        return info

    def checkpoint_saved(self) -> None:
        """Remember the greedy actor of the model checkpoint just written (``greedy_ensemble``)."""
        self.greedy.remember()

    def state_dict(self) -> dict[str, Any]:
        """Networks, optimisers, learning steps and both noise generators: an exact resume."""
        return {
            "actor": self.actor.state_dict(),
            "critics": self.critics.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critics_target": self.critics_target.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "learn_steps": self.learn_steps,
            "rng": self.rng.bit_generator.state,
            "noise_generator": self.noise_generator.get_state(),
        } | self.greedy.state_entry()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critics.load_state_dict(state["critics"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critics_target.load_state_dict(state["critics_target"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        self.learn_steps = int(state["learn_steps"])
        self.rng.bit_generator.state = state["rng"]
        self.noise_generator.set_state(state["noise_generator"])
        self.greedy.load_state_entry(state)
