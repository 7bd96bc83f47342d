"""DQN in one file, CleanRL-style, on tether's Gymnasium vector env: one Q-network shared by
every robot of every world (the paper's centralised training, decentralised execution).

    python examples/cleanrl_dqn.py --total-steps 60000

--total-steps counts vector steps: one tick of all --worlds worlds, i.e. worlds x robots robot
transitions. The hyperparameters are the learner's (learner/dqn.py; docs/task.md, The learners) in
its throughput mode (configs/dqn-throughput.yaml: 2 updates per tick of 8 worlds, ε decay 4e-6 per update).
At the end the greedy policy is tested on the first --eval-episodes seeds of the project's test
stream (learner/seeds.py: the worlds `tether eval` uses) and one line is printed:
    result: success_rate=... episodes=... wall_s=...
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

import tether.envs
from learner.observation import OBS_SCALE
from learner.seeds import episode_seed
from protocol import scenarios


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--total-steps", type=int, default=60_000, help="vector steps (ticks of all worlds)")
    p.add_argument("--worlds", type=int, default=8)
    p.add_argument("--robots", type=int, default=4)
    p.add_argument("--scenario", default="open", choices=scenarios.names())
    p.add_argument("--obstacles", type=int, default=0)
    p.add_argument("--failures", type=float, default=0.0)
    p.add_argument("--max-ticks", type=int, default=4500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--learning-rate", type=float, default=1e-4)
    p.add_argument("--gamma", type=float, default=0.99997)
    p.add_argument("--buffer-size", type=int, default=1_000_000)
    p.add_argument("--batch-size", type=int, default=100)
    p.add_argument("--updates-per-step", type=int, default=2)
    p.add_argument("--target-every", type=int, default=1000, help="updates between target copies")
    p.add_argument("--epsilon-decay", type=float, default=4e-6, help="per update, 1.0 down to 0.01")
    p.add_argument("--select-every", type=int, default=10_000, help="vector steps; 0: keep the last")
    p.add_argument("--select-episodes", type=int, default=10)
    p.add_argument("--eval-episodes", type=int, default=20)
    p.add_argument("--eval-max-ticks", type=int, default=4500)
    p.add_argument("--threads", type=int, default=1)
    return p.parse_args()


class QNetwork(nn.Module):
    """31 -> 64 -> 128 -> 9 (docs/task.md, The learners) on observations divided by the learner's
    fixed scales."""

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("inv_scale", torch.as_tensor(1.0 / OBS_SCALE))
        self.net = nn.Sequential(nn.Linear(31, 64), nn.ReLU(), nn.Linear(64, 128), nn.ReLU(),
                                 nn.Linear(128, 9))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs * self.inv_scale)


class Replay:
    """A ring of transitions; ``done`` is the success terminal only (time-outs bootstrap)."""

    def __init__(self, size: int) -> None:
        self.obs = np.zeros((size, 31), np.float32)
        self.next_obs = np.zeros((size, 31), np.float32)
        self.actions = np.zeros(size, np.int64)
        self.rewards = np.zeros(size, np.float32)
        self.done = np.zeros(size, np.float32)
        self.size, self.pos, self.full = size, 0, False

    def add(self, obs, actions, rewards, next_obs, done) -> None:
        i = (self.pos + np.arange(len(obs))) % self.size
        self.obs[i], self.actions[i], self.rewards[i], self.next_obs[i], self.done[i] = (
            obs, actions, rewards, next_obs, done)
        self.full |= self.pos + len(obs) >= self.size
        self.pos = (self.pos + len(obs)) % self.size

    def __len__(self) -> int:
        return self.size if self.full else self.pos

    def sample(self, rng: np.random.Generator, n: int):
        i = rng.integers(0, len(self), size=n)
        return tuple(torch.from_numpy(x[i]) for x in
                     (self.obs, self.actions, self.rewards, self.next_obs, self.done))


def evaluate(q: QNetwork, args: argparse.Namespace, stream: str, n: int) -> int:
    """Greedy successes on the first ``n`` seeds of ``stream``, all run side by side."""
    envs = tether.envs.vector_env(worlds=n, robots=args.robots, scenario=args.scenario,
                                  obstacles=args.obstacles, failures=args.failures,
                                  max_ticks=args.eval_max_ticks)
    obs, _ = envs.reset(seed=[episode_seed(stream, args.seed, i) for i in range(n)])
    ended = np.zeros(n, dtype=bool)
    successes = np.zeros(n, dtype=bool)
    while not ended.all():
        with torch.no_grad():
            actions = q(torch.from_numpy(obs)).argmax(1).numpy()
        obs, _, _, _, infos = envs.step(actions)
        world_end = (infos["success"] | (infos["tick"] == args.eval_max_ticks))[:: args.robots]
        successes |= ~ended & infos["success"][:: args.robots]
        ended |= world_end
    return int(successes.sum())


def main() -> None:
    args = parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    started = time.monotonic()
    envs = tether.envs.vector_env(worlds=args.worlds, robots=args.robots, scenario=args.scenario,
                                  obstacles=args.obstacles, failures=args.failures,
                                  max_ticks=args.max_ticks)
    q = QNetwork()
    q_target = copy.deepcopy(q)
    optimizer = torch.optim.Adam(q.parameters(), lr=args.learning_rate)
    replay = Replay(args.buffer_size)
    updates, episodes, successes = 0, 0, 0
    best, best_step, best_state = -1, args.total_steps, None

    obs, _ = envs.reset(seed=args.seed)
    was_done = np.zeros(envs.num_envs, dtype=bool)
    for step in range(args.total_steps):
        epsilon = max(0.01, 1.0 - args.epsilon_decay * updates)
        with torch.no_grad():
            actions = q(torch.from_numpy(obs)).argmax(1).numpy()
        explore = rng.random(envs.num_envs) < epsilon
        actions = np.where(explore, rng.integers(0, 9, envs.num_envs), actions)
        next_obs, rewards, terminated, truncated, infos = envs.step(actions)

        # NEXT_STEP autoreset: a step that follows a done is the reset, not a transition; the
        # step in which a robot fails is dropped too (the paper learns nothing from failures)
        real = ~was_done & ~infos["failed"]
        success = terminated & infos["success"]
        replay.add(obs[real], actions[real], rewards[real], next_obs[real], success[real])
        world_end = (infos["success"] | (infos["tick"] == args.max_ticks))[:: args.robots]
        episodes += int(world_end.sum())
        successes += int(infos["success"][:: args.robots].sum())
        was_done = terminated | truncated
        obs = next_obs

        if len(replay) >= args.batch_size:
            for _ in range(args.updates_per_step):
                o, a, r, n, d = replay.sample(rng, args.batch_size)
                with torch.no_grad():
                    target = r + args.gamma * (1.0 - d) * q_target(n).amax(1)
                loss = F.smooth_l1_loss(q(o).gather(1, a[:, None]).squeeze(1), target)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
                updates += 1
                if updates % args.target_every == 0:
                    q_target.load_state_dict(q.state_dict())
        if args.select_every and (step + 1) % args.select_every == 0:
            won = evaluate(q, args, "validation", args.select_episodes)
            print(f"step {step + 1}: validation {won}/{args.select_episodes}", flush=True)
            if won > best:
                best, best_step, best_state = won, step + 1, copy.deepcopy(q.state_dict())
        if (step + 1) % 5000 == 0:
            print(f"step {step + 1}: episodes {episodes}, training successes {successes}, "
                  f"epsilon {epsilon:.3f}, {time.monotonic() - started:.0f} s", flush=True)

    train_s = time.monotonic() - started
    if best_state is not None:
        q.load_state_dict(best_state)
    n = args.eval_episodes
    won = evaluate(q, args, "test", n)  # the test stream ignores the run seed
    print(f"result: success_rate={won / n:.3f} episodes={n} kept_step={best_step} "
          f"training_episodes={episodes} "
          f"vector_steps={args.total_steps} robot_transitions={args.total_steps * envs.num_envs} "
          f"train_s={train_s:.0f} wall_s={time.monotonic() - started:.0f}", flush=True)


if __name__ == "__main__":
    main()
