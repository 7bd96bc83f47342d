"""How often the scripted baseline carries the cylinder home, run in-process through VecEnv.

The baseline (learner/policies.py) turns each robot toward the goal and drives; if the drive,
the friction or the wiring of observations were wrong it would stop reaching the goal, so its
success rate is the simulator's end-to-end check (docs/task.md, Robots; the bar: >= 95 % of 100
open-arena episodes with 4 robots within 4,500 ticks).

    python -m bench.baseline_success                      # 2, 4, 8, 10 robots, open arena
    python -m bench.baseline_success --robots 4 --scenario cylinders --obstacles 2
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np

from learner.policies import BaselinePolicy, Policy
from protocol.messages import Act, EnvStatus
from protocol.scenarios import from_flat
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.vec_env import VecEnv


@dataclass(frozen=True)
class Outcome:
    """How one episode ended."""

    seed: int
    success: bool
    ticks: int


def run_episodes(specs: Iterable[EpisodeSpec], policy: Policy, n_envs: int,
                 settings: WorldSettings) -> list[Outcome]:
    """Run every episode of ``specs`` (their ``env`` is ignored) on ``n_envs`` environments,
    starting the next one wherever one ends; outcomes in the order the episodes ended."""
    pending = list(specs)[::-1]
    envs = VecEnv(n_envs, settings)
    step = envs.initial()
    seeds = [0] * n_envs
    outcomes: list[Outcome] = []
    while True:
        resets = []
        for env in np.flatnonzero(step.status == EnvStatus.DONE).tolist():
            outcomes.append(Outcome(seeds[env], bool(step.success[env]), int(step.tick[env])))
        free = np.flatnonzero(np.isin(step.status, (EnvStatus.IDLE, EnvStatus.DONE))).tolist()
        for env in free[: len(pending)]:
            spec = pending.pop()
            seeds[env] = spec.seed
            resets.append(replace(spec, env=env))
        if not resets and not np.isin(step.status, (EnvStatus.FIRST, EnvStatus.RUNNING)).any():
            return outcomes
        actions = policy.wheel_deltas(step.obs)
        step = envs.apply(Act(seq=step.seq, actions=actions, resets=tuple(resets)))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[2, 4, 8, 10])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--scenario", default="open")
    parser.add_argument("--obstacles", type=int, default=0)
    parser.add_argument("--gate-opening", type=float, default=10.0)
    parser.add_argument("--failures", type=float, default=0.0, help="failure_max_fraction")
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--max-delta", type=float, default=0.1, help="cm/s per tick")
    args = parser.parse_args(argv)
    settings = WorldSettings()
    print(f"baseline (max_delta_cm_s={args.max_delta}), {args.episodes} episodes each, "
          f"scenario {args.scenario}, obstacles {args.obstacles}, gate {args.gate_opening} m, "
          f"failures {args.failures}, time limit {settings.max_ticks} ticks")
    print(f"{'robots':>6} {'success':>8} {'mean ticks':>11} {'of successes':>13} {'wall s':>7}")
    params = from_flat(args.scenario, {"obstacles": args.obstacles, "gate_opening_m": args.gate_opening}, {})
    for robots in args.robots:
        specs = [EpisodeSpec(env=0, seed=args.first_seed + i, robots=robots,
                             scenario=args.scenario, params=params,
                             failure_max_fraction=args.failures)
                 for i in range(args.episodes)]
        started = time.perf_counter()
        outcomes = run_episodes(specs, BaselinePolicy(max_delta_cm_s=args.max_delta),
                                args.envs, settings)
        wall = time.perf_counter() - started
        wins = [o.ticks for o in outcomes if o.success]
        mean = f"{np.mean(wins):.0f}" if wins else "-"
        ticks = np.mean([o.ticks for o in outcomes])
        print(f"{robots:>6} {len(wins) / len(outcomes):>8.1%} {ticks:>11.0f} {mean:>13} {wall:>7.1f}")


if __name__ == "__main__":
    main()
