"""Stable-Baselines3 DQN on tether's vector env: one policy shared by every robot.

    python examples/sb3_dqn.py --total-steps 60000

SB3 wants SAME_STEP autoreset (a done slot's observation is already the next episode's first,
the final one in ``infos[i]["terminal_observation"]``); tether's vector env autoresets on the
NEXT step. ``SB3Robots`` bridges them exactly by giving each world its own single-world vector
env: when a world ends, all of its slots are done together, so it takes the reset step at once
(its robots' actions there are void anyway). The price is that worlds are stepped one by one,
not batched. Failures are refused: SB3 cannot leave a failed robot's slot out of its replay.

--total-steps counts vector steps (one tick of every world); the hyperparameters follow the
learner's DQN (docs/task.md, The learners) where SB3 has the same knob; --gamma and --learning-rate
give a shorter horizon and a larger step (0.999 and 3e-4 solved the open arena; docs/envs.md). At
the end the greedy policy is tested on the first --eval-episodes seeds of the test stream and one line is
printed:   result: success_rate=... episodes=... wall_s=...
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.vec_env import VecEnv

import tether.envs
from learner.observation import OBS_SCALE
from learner.seeds import episode_seed


class SB3Robots(VecEnv):
    """SB3's VecEnv over ``worlds`` single-world tether vector envs; observations are divided
    by the learner's fixed scales (learner/observation.py)."""

    render_mode = None

    def __init__(self, worlds: int, seed: int, **world) -> None:
        if world.get("failures", 0.0):
            raise ValueError("SB3Robots needs failures=0: SB3 cannot mask a failed robot's slot")
        self.envs = [tether.envs.vector_env(worlds=1, **world) for _ in range(worlds)]
        self.robots, self.seed_ = self.envs[0].num_envs, seed
        self.max_ticks = self.envs[0].config.world.max_ticks
        space = self.envs[0].single_observation_space
        observations = spaces.Box(space.low / OBS_SCALE, space.high / OBS_SCALE, dtype=np.float32)
        super().__init__(worlds * self.robots, observations, self.envs[0].single_action_space)

    def reset(self):
        self.reset_infos = [{} for _ in range(self.num_envs)]
        obs = [env.reset(seed=self.seed_ + w)[0] for w, env in enumerate(self.envs)]
        return np.concatenate(obs) / OBS_SCALE

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(len(self.envs), self.robots)

    def step_wait(self):
        out = [self._step_world(env, a) for env, a in zip(self.envs, self._actions, strict=True)]
        obs, rewards, dones = (np.concatenate([o[i] for o in out]) for i in range(3))
        return obs / OBS_SCALE, rewards, dones, [info for o in out for info in o[3]]

    def _step_world(self, env, actions):
        obs, rewards, terminated, truncated, info = env.step(actions)
        ended = bool(info["success"][0] or info["tick"][0] == self.max_ticks)
        infos = [{} for _ in range(self.robots)]
        if ended:  # NEXT_STEP -> SAME_STEP: take the world's reset step now
            for i, item in enumerate(infos):
                item["terminal_observation"] = obs[i] / OBS_SCALE
                item["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                item["success"] = bool(info["success"][0])
            obs = env.step(actions)[0]
        return obs, rewards, np.full(self.robots, ended), infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name, value, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        raise NotImplementedError(method_name)

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(list(self._get_indices(indices)))


def evaluate(model: DQN, robots: int, episodes: int, max_ticks: int) -> int:
    """Greedy successes on the first ``episodes`` test seeds, side by side."""
    envs = tether.envs.vector_env(worlds=episodes, robots=robots, max_ticks=max_ticks)
    obs, _ = envs.reset(seed=[episode_seed("test", 0, i) for i in range(episodes)])
    ended, won = np.zeros(episodes, bool), np.zeros(episodes, bool)
    while not ended.all():
        actions, _ = model.predict(obs / OBS_SCALE, deterministic=True)
        obs, _, _, _, infos = envs.step(actions)
        won |= ~ended & infos["success"][::robots]
        ended |= (infos["success"] | (infos["tick"] == max_ticks))[::robots]
    return int(won.sum())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--total-steps", type=int, default=60_000, help="vector steps (ticks of all worlds)")
    p.add_argument("--worlds", type=int, default=8)
    p.add_argument("--robots", type=int, default=4)
    p.add_argument("--max-ticks", type=int, default=4500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--eval-max-ticks", type=int, default=4500)
    p.add_argument("--gamma", type=float, default=0.99997, help="the paper's; 0.999 solved the open arena")
    p.add_argument("--learning-rate", type=float, default=1e-4, help="the paper's; dqn-fast: 3e-4")
    args = p.parse_args()
    torch.set_num_threads(1)
    started = time.monotonic()
    env = SB3Robots(args.worlds, args.seed, robots=args.robots, max_ticks=args.max_ticks)
    model = DQN("MlpPolicy", env, learning_rate=args.learning_rate, buffer_size=1_000_000,
                batch_size=100, gamma=args.gamma, learning_starts=1000, train_freq=(1, "step"),
                gradient_steps=2,
                target_update_interval=1000 * env.num_envs // 2, exploration_fraction=0.5,
                exploration_final_eps=0.01, policy_kwargs={"net_arch": [64, 128]},
                seed=args.seed, device="cpu")
    model.learn(total_timesteps=args.total_steps * env.num_envs)
    train_s = time.monotonic() - started
    won = evaluate(model, args.robots, args.eval_episodes, args.eval_max_ticks)
    print(f"result: success_rate={won / args.eval_episodes:.3f} episodes={args.eval_episodes} "
          f"vector_steps={args.total_steps} train_s={train_s:.0f} "
          f"wall_s={time.monotonic() - started:.0f}", flush=True)


if __name__ == "__main__":
    main()
