"""One learner serving 1, 2 and 4 simulator processes: environment ticks per second.

    python -m bench.scaling_bench [--quick]

Each simulator steps E environments of 4 robots; the learner holds the episodes until every
simulator has joined, so all episodes run side by side and the longest episode's wall time is
the run's. Two learners: the hand-written baseline (inference only: the learner's work is one
small policy call per Step) and DDQN in throughput mode (one update per 4 environment ticks).
Each K runs twice, with the learner answering all waiting Steps with one forward pass
(``batch_steps``, the default) and one message at a time; ratios are against one simulator and
against one-at-a-time, in the same run. On a machine with C cores, simulators beyond C - 1 can
only share cores with the learner.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from learner.records import read_records
from tether.launch import run_experiment

LEARNERS = {
    "baseline": (None, {"policy": "baseline"}),
    "ddqn-train": ("configs/ddqn-throughput.yaml", {"training.tensorboard": False,
                                                    "training.device": "cpu"}),
}


def ticks_per_s(config: str | None, overrides: dict, processes: int, envs: int, ticks: int) -> float:
    with tempfile.TemporaryDirectory(prefix="tether-bench-") as scratch:
        run_dir = Path(scratch) / "run"
        run_experiment(config, overrides | {
            "episodes.count": processes * envs, "episodes.robots": 4, "world.max_ticks": ticks,
            "sims.processes": processes, "sims.envs": envs,
            "progress_bar": False, "message_log": False}, run_dir)
        records = read_records(run_dir)
        return sum(r["ticks"] for r in records) / max(r["wall_s"] for r in records)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter episodes")
    parser.add_argument("--envs", type=int, default=4, help="environments per simulator")
    args = parser.parse_args(argv)
    ticks = 300 if args.quick else 1200
    print(f"tether scaling bench: 1 learner, K simulators x {args.envs} envs x 4 robots, "
          f"{ticks}-tick episodes, {os.cpu_count()} CPUs; env ticks/s")
    print(f"{'learner':11s} {'K':>2s} {'batched':>8s} {'one by one':>11s} {'batched/one':>12s} "
          f"{'vs K=1':>7s}")
    for name, (config, overrides) in LEARNERS.items():
        single = None
        for processes in (1, 2, 4):
            batched = ticks_per_s(config, overrides, processes, args.envs, ticks)
            one = ticks_per_s(config, overrides | {"batch_steps": False}, processes, args.envs, ticks)
            single = single or batched
            print(f"{name:11s} {processes:2d} {batched:8.0f} {one:11.0f} {batched / one:12.2f} "
                  f"{batched / single:7.2f}", flush=True)


if __name__ == "__main__":
    main()
