"""Paper-mode training speed through the real pipeline against the bare update cost.

    python -m bench.training_bench [--quick]

For DQN and TD3 (4 robots, one simulator process with one environment, one update per tick):
runs two training episodes through `tether run` (real processes, loopback TCP) and reads the
second one's ticks per second from its record, after warm-up: the first episode holds the
start-up and the ticks before the memory holds a batch, when nothing is learned. Then it times
the bare ``update`` of the same networks in this process. The ratio says how far the pipeline
is from its own floor, the update. On a machine with the CPUs for it, the episodes run again
with `sims.pin_cpus: true` (the learner and the simulator pinned apart), printed beside the
default with the ratio.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch

from bench.update_bench import BATCH, filled_replay, median_s
from learner.algorithms import make_algorithm
from learner.records import read_records
from tether.affinity import PinningError, this_machine
from tether.launch import run_experiment

TICKS = {"dqn": 3000, "td3": 600}
"""Ticks of each of the two training episodes per algorithm (TD3's update is ~10x dearer)."""


def pipeline_ticks_per_s(name: str, ticks: int, pinned: bool = False) -> float:
    with tempfile.TemporaryDirectory(prefix="tether-bench-") as scratch:
        run_dir = Path(scratch) / "run"
        run_experiment(f"configs/{name}.yaml", {
            "episodes.count": 2, "world.max_ticks": ticks, "progress_bar": False,
            "training.tensorboard": False, "training.device": "cpu",
            "sims.pin_cpus": pinned}, run_dir)
        warm_up, measured = read_records(run_dir)
        return measured["ticks"] / measured["wall_s"]


def bare_updates_per_s(name: str, calls: int) -> float:
    torch.set_num_threads(1)
    algo = make_algorithm(name, None, seed=0, device="cpu")
    replay = filled_replay(continuous=name == "td3", rng=np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for _ in range(10):
        algo.update(replay.sample(BATCH, rng))
    return 1.0 / median_s(lambda: algo.update(replay.sample(BATCH, rng)), calls)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter episodes, fewer calls")
    args = parser.parse_args(argv)
    scale = 0.2 if args.quick else 1.0
    print("tether training bench: paper mode, 4 robots, 1 simulator x 1 env, 1 update per tick")
    try:
        can_pin = bool(this_machine(learner_threads=1))
    except PinningError:
        can_pin = False
    print(f"{'algo':5s} {'pipeline ticks/s':>17s} {'bare updates/s':>15s} {'pipeline/bare':>14s}"
          + (f" {'pinned ticks/s':>15s} {'pinned/default':>15s}" if can_pin else ""))
    for name, ticks in TICKS.items():
        ticks = max(200, int(ticks * scale))
        pipeline = pipeline_ticks_per_s(name, ticks)
        bare = bare_updates_per_s(name, calls=int(200 * scale) or 20)
        line = f"{name:5s} {pipeline:17.0f} {bare:15.0f} {pipeline / bare:14.2f}"
        if can_pin:
            pinned = pipeline_ticks_per_s(name, ticks, pinned=True)
            line += f" {pinned:15.0f} {pinned / pipeline:15.2f}"
        print(line)


if __name__ == "__main__":
    main()
