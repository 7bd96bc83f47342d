"""One learner serving 1, 2 and 4 simulator processes: environment ticks per second; and the
whole pipeline against the simulator alone.

    python -m bench.scaling_bench [--quick] [--baseline-tree DIR]

Each simulator steps E environments of 4 robots; the learner holds the episodes until every
simulator has joined, so all episodes run side by side and the longest episode's wall time is
the run's. Two learners: the hand-written baseline (inference only: the learner's work is one
small policy call per Step) and DDQN in throughput mode (one update per 4 environment ticks).
Each K runs twice, with the learner answering all waiting Steps with one forward pass
(``batch_steps``, the default) and one message at a time; ratios are against one simulator and
against one-at-a-time, in the same run. On a machine with C cores, simulators beyond C - 1 can
only share cores with the learner.

End to end (``end_to_end``, first): the simulator alone at E = 64, 4 robots (robot-ticks per CPU
second of ``VecEnv.apply``, bench.sim_bench), the evaluation `tether eval --policy baseline
--robots 4 --envs 64 --episodes 256` as a user runs it (episodes x mean ticks x robots over its
wall time, start-up included), their ratio, and paper-mode DQN and TD3 training ticks/s
(bench.training_bench). Each figure is taken in a fresh process run in a source tree, so that
``--baseline-tree`` (e.g. an older commit checked out with `git worktree add`) is measured the
same way, alternating with this tree, in the same run; medians of the repeats.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

from bench.trees import ROOT, medians_in_turns
from learner.records import read_records
from tether.launch import run_experiment

EVAL_ARGS = ("--policy", "baseline", "--robots", "4", "--envs", "64", "--episodes", "256")
"""The issue's end-to-end case: `tether eval` with these arguments."""
EVAL_ROBOTS = 4
FIGURES = {
    "sim_alone": "simulator alone, E=64, robot-ticks/CPU s",
    "eval": "tether eval end to end, robot-ticks/s",
    "eval_vs_sim": "end to end / simulator alone",
    "eval_2x32": "the same, 2 simulators x 32 envs",
    "paper_dqn": "paper mode DQN, ticks/s",
    "paper_td3": "paper mode TD3, ticks/s",
}
"""What ``end_to_end`` returns, and how the table names it."""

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


def _in_tree(tree: Path, code: str) -> float:
    """The number printed by Python ``code`` run in a fresh process in source tree ``tree``."""
    done = subprocess.run([sys.executable, "-c", code], cwd=tree, check=True,
                          capture_output=True, text=True)
    return float(done.stdout.split()[-1])


def timed_eval(tree: Path, *extra: str) -> tuple[float, float, dict]:
    """`tether eval` (EVAL_ARGS, then ``extra``) run in ``tree``: its wall time, start-up
    included, the robot-ticks it stepped, and the learner's stats.json."""
    with tempfile.TemporaryDirectory(prefix="tether-bench-") as scratch:
        run_dir = Path(scratch) / "eval"
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "tether", "eval", *EVAL_ARGS, *extra,
                               "--run-dir", str(run_dir)], cwd=tree, check=True,
                              capture_output=True, text=True)
        wall = time.perf_counter() - started
        stats = json.loads((run_dir / "stats.json").read_text())
    summary = json.loads(done.stdout)
    return wall, summary["episodes"] * summary["mean_ticks"] * EVAL_ROBOTS, stats


def _eval_rate(tree: Path, *extra: str) -> float:
    """Robot-ticks per wall second of `tether eval`, start-up included."""
    wall, robot_ticks, _ = timed_eval(tree, *extra)
    return robot_ticks / wall


def _one_round(tree: Path, quick: bool) -> dict[str, float]:
    robot_ticks, dqn_ticks, td3_ticks = (15_000, 600, 200) if quick else (50_000, 3000, 600)
    figures = {
        "sim_alone": _in_tree(tree, "from bench.sim_bench import throughput; "
                                    f"print(throughput(64, 4, {robot_ticks}, 3)['cpu'])"),
        "eval": _eval_rate(tree),
        "eval_2x32": _eval_rate(tree, "--sims", "2", "--envs", "32"),
    }
    for name, ticks in (("dqn", dqn_ticks), ("td3", td3_ticks)):
        figures[f"paper_{name}"] = _in_tree(
            tree, f"from bench.training_bench import pipeline_ticks_per_s as rate; "
                  f"print(rate({name!r}, {ticks}))")
    figures["eval_vs_sim"] = figures["eval"] / figures["sim_alone"]
    return figures


def end_to_end(trees: dict[str, Path], quick: bool = False,
               repeats: int = 3) -> dict[str, dict[str, float]]:
    """``FIGURES`` for each named source tree: the median of ``repeats`` rounds, the trees taking
    turns within each round so that they share the machine's load alike."""
    return medians_in_turns(trees, partial(_one_round, quick=quick), repeats)


def print_end_to_end(figures: dict[str, dict[str, float]]) -> None:
    names = list(figures)
    print(f"{'':40s}" + "".join(f" {name:>12s}" for name in names)
          + (f" {names[0] + '/' + names[1]:>14s}" if len(names) == 2 else ""))
    for key, label in FIGURES.items():
        values = [figures[name][key] for name in names]
        shown = "".join(f" {v:12.2f}" if key == "eval_vs_sim" else f" {v:12,.0f}" for v in values)
        ratio = f" {values[0] / values[1]:14.2f}" if len(values) == 2 else ""
        print(f"{label:40s}{shown}{ratio}", flush=True)


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    """Print both tables; return the end-to-end figures (``end_to_end``), for bench.all."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter episodes")
    parser.add_argument("--envs", type=int, default=4, help="environments per simulator")
    parser.add_argument("--baseline-tree", type=Path, default=None,
                        help="also measure the end-to-end figures in this source tree")
    parser.add_argument("--end-to-end-only", action="store_true",
                        help="skip the K-simulator table")
    parser.add_argument("--repeats", type=int, default=None,
                        help="rounds of the end-to-end figures (default 3, 1 with --quick)")
    args = parser.parse_args(argv)
    if args.repeats is not None and args.repeats < 1:
        parser.error("--repeats must be at least 1")
    if args.baseline_tree is not None and not (args.baseline_tree / "tether").is_dir():
        parser.error(f"--baseline-tree {args.baseline_tree}: not a tether source tree")
    trees = {"now": ROOT}
    if args.baseline_tree is not None:
        trees["before"] = args.baseline_tree.resolve()
    repeats = args.repeats or (1 if args.quick else 3)
    print(f"tether end to end against the simulator alone, {os.cpu_count()} CPUs; medians of "
          f"{repeats}")
    figures = end_to_end(trees, args.quick, repeats)
    print_end_to_end(figures)
    if args.end_to_end_only:
        return figures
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
    return figures


if __name__ == "__main__":
    main()
