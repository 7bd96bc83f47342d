"""Wall-clock time to 90 % validation success, open arena, 4 robots, per method and mode.

    python -m bench.time_to_target [--methods ddqn td3 ...] [--modes throughput paper]
                                   [--budget-min 30] [--validation-episodes 20] [--out FILE]

Each method trains through `tether run` (real processes, loopback TCP) with its paper-mode
config (configs/METHOD.yaml) or its throughput-mode one (configs/METHOD-throughput.yaml) until
the budget is spent, or until its training episodes have succeeded ≥ 90 % over the last 20 and
MARGIN more checkpoints were written (greedy validation can trail the exploring episodes).
Then its checkpoints are validated in the order they were written, greedy on validation seeds
as `tether select` does, starting at the first one whose 20-episode training window had
reached 50 % (checkpoints before it are not tried: a conservative shortcut), and stopping at
the first that reaches 90 %; when no window reached 50 %, the last checkpoint is validated, to
say how far the run got. The time to target is when that checkpoint was written
(events.jsonl), counted from the start of `tether run`; validation runs after training, so it
takes no time from it. The baseline of the same run is the fixed controller on the same
validation seeds; the ratio is paper-mode time over throughput-mode time per method.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from learner.config import load_config
from learner.records import read_events, read_records
from learner.run_dir import CHECKPOINT_DIR
from tether.evaluate import evaluate, validate

TARGET = 0.9
WINDOW = 20
"""Training episodes in the moving success rate that stops training and picks the first
checkpoint worth validating."""
FIRST_TRIED = 0.5
MARGIN = 2
"""Checkpoints written after the training window reached TARGET, before training stops."""
CHECKPOINT_EVERY = {"paper": 5, "throughput": 10}
"""Episodes between checkpoints: paper mode runs one environment, throughput mode 8 or 16."""
POLL_S = 2.0
STOP_WAIT_S = 60.0


def config_path(method: str, mode: str) -> str:
    return f"configs/{method}.yaml" if mode == "paper" else f"configs/{method}-throughput.yaml"


@dataclass
class Training:
    """What one budgeted training run left: its records, and when each checkpoint appeared."""

    run_dir: Path
    seconds: float
    stopped_by: str
    records: list[dict[str, Any]]
    written_s: dict[int, float] = field(default_factory=dict)
    """Episodes held by each checkpoint -> seconds from the start of the run to its writing."""


def window_rates(records: list[dict[str, Any]]) -> list[float | None]:
    """Training success over the last WINDOW finished episodes, after each record."""
    successes = [bool(r["success"]) for r in records]
    return [sum(successes[i + 1 - WINDOW : i + 1]) / WINDOW if i + 1 >= WINDOW else None
            for i in range(len(successes))]


def train(config: str, every: int, budget_s: float, run_dir: Path, log: Path) -> Training:
    """Run `tether run` until the budget, the trigger plus MARGIN checkpoints, or its end."""
    sets = {"progress_bar": "false", "message_log": "false", "training.tensorboard": "false",
            "training.device": '"cpu"', "training.checkpoint_every_episodes": str(every)}
    argv = [sys.executable, "-m", "tether", "run", "--config", config, "--run-dir", str(run_dir)]
    for key, value in sets.items():
        argv += ["--set", f"{key}={value}"]
    start = time.time()
    with log.open("w") as stderr:
        process = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=stderr, stderr=stderr,
                                   start_new_session=True)
    stopped_by = "budget"
    while time.time() - start < budget_s:
        if process.poll() is not None:
            stopped_by = "end of run" if process.returncode == 0 else f"exit {process.returncode}"
            break
        if trigger_passed(run_dir, every):
            stopped_by = "training window ≥ 90 %"
            break
        time.sleep(POLL_S)
    seconds = time.time() - start
    _stop(process)
    written = {e["episodes"]: e["time"] - start
               for e in read_events(run_dir) if e["event"] == "checkpoint"}
    return Training(run_dir, seconds, stopped_by, read_records(run_dir), written)


def trigger_passed(run_dir: Path, every: int) -> bool:
    if not (run_dir / "episodes.jsonl").exists():
        return False
    rates = window_rates(read_records(run_dir))
    first = next((i + 1 for i, rate in enumerate(rates) if rate is not None and rate >= TARGET),
                 None)
    return first is not None and len(rates) >= first + MARGIN * every


def _stop(process: subprocess.Popen) -> None:
    """Ctrl-C to the run's process group (the launcher stops its children), then SIGKILL."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout=STOP_WAIT_S)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def first_validated(training: Training, episodes: int) -> dict[str, Any]:
    """Validate checkpoints in order from the first worth trying; the first at TARGET wins."""
    rates = window_rates(training.records)
    trained = load_config(training.run_dir / "config.yaml")
    tried: list[dict[str, Any]] = []

    def window(count: int) -> float | None:
        return rates[count - 1] if count <= len(rates) else None

    def validation(count: int) -> float:
        checkpoint = training.run_dir / CHECKPOINT_DIR / f"episode-{count:05d}.pt"
        rate = validate(checkpoint, trained, episodes)["success_rate"]
        tried.append({"episodes": count, "written_s": round(training.written_s[count], 1),
                      "training_window": window(count), "validation": rate})
        print(f"  checkpoint {count:5d} at {training.written_s[count] / 60:6.1f} min: "
              f"validation {rate:.0%}", flush=True)
        return rate

    written = sorted(training.written_s)
    first = next((i for i, count in enumerate(written) if (window(count) or 0.0) >= FIRST_TRIED),
                 None)
    # No window reached FIRST_TRIED: the last checkpoint alone, to say how far the run got.
    for count in written[first:] if first is not None else written[-1:]:
        if validation(count) >= TARGET:
            finished = training.records[:count]
            return {"reached": True, "minutes": round(training.written_s[count] / 60, 1),
                    "episodes": count, "env_ticks": sum(r["ticks"] for r in finished),
                    "learn_steps": finished[-1].get("learn_steps"), "tried": tried}
    return {"reached": False, "tried": tried}


def baseline_validation(episodes: int) -> float:
    summary = evaluate({"policy": "baseline", "episodes.count": episodes, "episodes.robots": 4,
                        "episodes.scenario": "open", "episodes.seed_stream": "validation"})
    return summary["success_rate"]


def measure(method: str, mode: str, budget_s: float, episodes: int, scratch: Path) -> dict:
    config = config_path(method, mode)
    every = CHECKPOINT_EVERY[mode]
    run_dir = scratch / f"{method}-{mode}"
    print(f"{method} {mode}: training ({config}, budget {budget_s / 60:.0f} min)", flush=True)
    training = train(config, every, budget_s, run_dir, scratch / f"{method}-{mode}.log")
    print(f"  stopped by {training.stopped_by} after {training.seconds / 60:.1f} min, "
          f"{len(training.records)} episodes", flush=True)
    return {"method": method, "mode": mode, "config": config, "budget_min": budget_s / 60,
            "trained_min": round(training.seconds / 60, 1), "stopped_by": training.stopped_by,
            "episodes_trained": len(training.records), "checkpoint_every": every,
            **first_validated(training, episodes)}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", default=["ddqn"],
                        choices=["dqn", "ddqn", "ddpg", "td3"])
    parser.add_argument("--modes", nargs="+", default=["throughput"],
                        choices=["throughput", "paper"])
    parser.add_argument("--budget-min", type=float, default=30.0, help="training wall-clock cap")
    parser.add_argument("--validation-episodes", type=int, default=20)
    parser.add_argument("--out", type=Path, help="also write the results here as JSON")
    parser.add_argument("--quick", action="store_true", help="a 2-minute budget")
    args = parser.parse_args(argv)
    budget_s = 120.0 if args.quick else args.budget_min * 60
    print(f"tether time to {TARGET:.0%} validation success: open arena, 4 robots, "
          f"{args.validation_episodes} validation episodes a checkpoint")
    baseline = baseline_validation(args.validation_episodes)
    print(f"baseline (fixed controller) on the same validation seeds: {baseline:.0%}")
    with tempfile.TemporaryDirectory(prefix="tether-ttt-") as scratch:
        results = [measure(method, mode, budget_s, args.validation_episodes, Path(scratch))
                   for method in args.methods for mode in args.modes]
    print(f"\n{'method':6s} {'mode':10s} {'reached':>8s} {'minutes':>8s} {'episodes':>9s} "
          f"{'env ticks':>10s} {'stopped by':>24s}")
    for r in results:
        reached = "yes" if r["reached"] else "no"
        minutes = f"{r['minutes']:.1f}" if r["reached"] else f"> {r['trained_min']:.0f}"
        episodes = r["episodes"] if r["reached"] else r["episodes_trained"]
        ticks = f"{r['env_ticks']:,}" if r["reached"] else "-"
        print(f"{r['method']:6s} {r['mode']:10s} {reached:>8s} {minutes:>8s} {episodes:>9} "
              f"{ticks:>10s} {r['stopped_by']:>24s}")
    by_mode = {(r["method"], r["mode"]): r for r in results if r["reached"]}
    for method in args.methods:
        if (method, "paper") in by_mode and (method, "throughput") in by_mode:
            ratio = by_mode[method, "paper"]["minutes"] / by_mode[method, "throughput"]["minutes"]
            print(f"{method}: paper mode takes {ratio:.2f}x the time of throughput mode")
    if args.out:
        args.out.write_text(json.dumps({"baseline_validation": baseline, "target": TARGET,
                                        "results": results}, indent=2) + "\n")


if __name__ == "__main__":
    main()
