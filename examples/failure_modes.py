"""How a trained checkpoint's greedy episodes end, one line each, through the PettingZoo env.

    python examples/failure_modes.py models/dqn-fast-open-4.pt --episodes 20

The episodes are those `tether select` validates on (``--stream validation``, the run seed 0
unless ``--run-seed``) or `tether eval` tests on (``--stream test``), in the world and episodes
the checkpoint was trained on (as `tether select` reads them: a gate curriculum's final opening)
unless ``--robots`` or ``--failures`` change the team, and the checkpoint acts greedily, as it
does there.
Each episode is one of:
- ``success``: the cylinder reached the goal;
- ``wall``: a time-out with the cylinder's centre within ``WALL_MARGIN_M`` of the arena's border
  for more than ``WALL_TICKS`` ticks: driven into a wall and held there;
- ``slow``: any other time-out: the aggregate crawled, wandered or stalled in the open;
- ``failed``: every robot failed before the end (the ``failures`` scenario).
with its ticks, the cylinder's mean speed, the distance it had left to the goal, the robots' mean
reward a tick and their discounted return from the start at the checkpoint's own γ (what the
learner's values could tell this episode from a faster one), and how the live robots drove: their
mean forward wheel speed (negative: backward) and the mean cosine of the angle from each robot to
the goal in its own frame (1: facing it).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import tether.envs
from learner.checkpoint import load_checkpoint
from learner.config import ExperimentConfig
from learner.seeds import episode_seed
from learner.trainer import load_trained
from protocol.schema import from_dict
from sim_server.observe import GOAL_ANGLE, WHEELS
from sim_server.physics import ARENA_HALF_LENGTH_M, ARENA_HALF_WIDTH_M, TICK_S
from tether.evaluate import trained_episodes

WALL_MARGIN_M = 0.8
"""The cylinder (radius 0.5 m) with robots on its wall side is pressed against it within this."""
WALL_TICKS = 500


def classify(path: np.ndarray, success: bool, timed_out: bool) -> str:
    """The ending of an episode whose cylinder centre went through ``path`` (T, 2), in metres."""
    if success:
        return "success"
    if not timed_out:
        return "failed"
    near_wall = ((np.abs(path[:, 0]) > ARENA_HALF_LENGTH_M - WALL_MARGIN_M)
                 | (np.abs(path[:, 1]) > ARENA_HALF_WIDTH_M - WALL_MARGIN_M))
    return "wall" if near_wall.sum() > WALL_TICKS else "slow"


def run_episode(algorithm, env, seed: int, gamma: float) -> dict:
    """One greedy episode: its ending, ticks, mean cylinder speed, distance left, and the live
    robots' mean reward a tick and discounted return (at ``gamma``) from the start."""
    obs, _ = env.reset(seed=seed)
    robots = len(env.agents)
    start = env.state()
    goal, path, rewards, forward, facing = start[0:2], [start[2:4]], [], [], []
    success = timed_out = False
    while env.agents:
        agents = list(env.agents)
        seen = np.stack([obs[a] for a in agents])
        forward.append(seen[:, WHEELS].mean())
        facing.append(np.cos(seen[:, GOAL_ANGLE]).mean())
        actions = algorithm.act(seen, explore=False)
        obs, tick_rewards, _, truncations, infos = env.step(dict(zip(agents, actions, strict=True)))
        rewards.append(np.mean(list(tick_rewards.values())))
        path.append(env.state()[2:4])
        success = success or any(info["success"] for info in infos.values())
        timed_out = timed_out or any(truncations.values())
    path = np.array(path)
    ticks = len(path) - 1
    travelled_m = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    return {
        "seed": seed,
        "robots": robots,
        "ending": classify(path, success, timed_out),
        "ticks": ticks,
        "mean_speed_cm_s": round(travelled_m / (ticks * TICK_S) * 100.0, 2),
        "goal_distance_m": round(float(np.hypot(*(path[-1] - goal))), 2),
        "mean_reward": round(float(np.mean(rewards)), 3),
        "discounted_return": round(float(np.dot(gamma ** np.arange(ticks), rewards)), 1),
        "wheel_forward_cm_s": round(float(np.mean(forward)), 2),
        "facing_goal": round(float(np.mean(facing)), 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--stream", choices=("validation", "test"), default="validation")
    parser.add_argument("--run-seed", type=int, default=0)
    parser.add_argument("--max-ticks", type=int, default=4500)
    parser.add_argument("--robots", type=int, help="a team of this size (default: as trained)")
    parser.add_argument("--failures", type=float,
                        help="up to this fraction of robots failing (default: as trained)")
    parser.add_argument("--out", type=Path, help="also write the episodes here, as JSON")
    args = parser.parse_args()

    algorithm = load_trained(args.checkpoint, "cpu")
    trained = from_dict(ExperimentConfig, load_checkpoint(args.checkpoint)["config"])
    episodes = trained_episodes(trained)  # what `tether select` validates on
    if args.robots is not None:
        episodes["robots"] = args.robots
    if args.failures is not None:
        episodes["failure_max_fraction"] = args.failures
    continuous = algorithm.space.action_shape != ()
    env = tether.envs.parallel_env(
        scenario=episodes["scenario"], robots=episodes["robots"], obstacles=episodes["obstacles"],
        gate_opening_m=episodes["gate_opening_m"], failures=episodes["failure_max_fraction"],
        **episodes["scenario_params"], continuous=continuous, max_ticks=args.max_ticks, world=trained.world,
        action_scale=algorithm.config.action_scale if continuous else "paper")
    played = []
    for index in range(args.episodes):
        played.append(run_episode(algorithm, env, episode_seed(args.stream, args.run_seed, index),
                                  algorithm.config.gamma))
        print(json.dumps(played[-1]), flush=True)
    endings = [e["ending"] for e in played]
    print("result: " + " ".join(f"{kind}={endings.count(kind)}"
                                for kind in ("success", "wall", "slow", "failed"))
          + f" episodes={len(played)}")
    if args.out:
        args.out.write_text(json.dumps({"checkpoint": str(args.checkpoint), "stream": args.stream,
                                        "episodes": played}, indent=1))


if __name__ == "__main__":
    main()
