"""Wall-clock time to 90 % validation success, open arena, 4 robots, per method and mode.

    python -m bench.time_to_target [--methods ddqn td3 ...] [--modes throughput paper fast]
                                   [--seeds 3] [--first-seed 0] [--steadiness-episodes 300]
                                   [--budget-min 30] [--validation-episodes 20] [--out FILE]

Each method trains through `tether run` (real processes, loopback TCP) with its paper-mode
config (configs/METHOD.yaml), its throughput-mode one (configs/METHOD-throughput.yaml) or its
fast variant (configs/METHOD-fast.yaml, its own early stop switched off so that all modes stop
alike) until the budget is spent, or until its training episodes have succeeded ≥ 90 % over the last 20 and
MARGIN more checkpoints were written (greedy validation can trail the exploring episodes), or as
many as its greedy ensemble holds when that is more (`greedy_ensemble`: the greedy policy at a
checkpoint averages it and the ones before, so it lags by design).
Then its checkpoints are validated in the order they were written, greedy on validation seeds
as `tether select` does, starting at the first one whose 20-episode training window had
reached 50 % (checkpoints before it are not tried: a conservative shortcut), and stopping at
the first that reaches 90 %; when no window reached 50 %, the last checkpoint is validated, to
say how far the run got. The time to target is when that checkpoint was written
(events.jsonl), counted from the start of `tether run`; validation runs after training, so it
takes no time from it. The baseline of the same run is the fixed controller on the same
validation seeds; the ratio is paper-mode time over throughput-mode time per method.

One run says little about a learner, so each method and mode trains with seeds S..S+N-1
(--first-seed S, default 0; --seeds N; the config's `seed` overridden), one after the other,
and the figures are the median and range over them; a seed that does not reach the target
counts as slower than every seed that does.

With --steadiness-episodes K, a run that reached the target is resumed (`tether run --resume`)
until K episodes past that first checkpoint, and every checkpoint after it is validated the same
way: steadiness is the share of them at >= 90 %, which says whether the first success lasted.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from learner.algorithms import default_config
from learner.atomic import write_text_atomically
from learner.config import load_config
from learner.provenance import provenance
from learner.records import read_events, read_records
from learner.run_dir import CHECKPOINT_DIR
from tether.evaluate import evaluate, validate
from tether.lifetime import ending_with_this_process

TARGET = 0.9
WINDOW = 20
"""Training episodes in the moving success rate that stops training and picks the first
checkpoint worth validating."""
FIRST_TRIED = 0.5
MARGIN = 2
"""Checkpoints written after the training window reached TARGET, before training stops (at
least; see ``margin_checkpoints``)."""
CONFIGS = {"paper": "configs/{}.yaml", "throughput": "configs/{}-throughput.yaml",
           "fast": "configs/{}-fast.yaml"}
CHECKPOINT_EVERY = {"paper": 5, "throughput": 10, "fast": 10}
"""Episodes between checkpoints: paper mode runs one environment, the others 8 or 16."""
POLL_S = 2.0
STOP_WAIT_S = 60.0


def config_path(method: str, mode: str) -> str:
    return CONFIGS[mode].format(method)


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


def margin_checkpoints(config: str) -> int:
    """MARGIN, or the config's greedy ensemble size when larger: then the last checkpoint
    written before training stops acts greedily with checkpoints from past the trigger only."""
    trained = load_config(config)
    return max(MARGIN, default_config(trained.policy, trained.algorithm).greedy_ensemble)


def train(config: str, every: int, margin: int, budget_s: float, run_dir: Path, log: Path,
          seed: int) -> Training:
    """Run `tether run` until the budget, the trigger plus its margin, or its end."""
    sets = {"seed": str(seed), "progress_bar": "false", "message_log": "false",
            "training.tensorboard": "false", "training.device": '"cpu"',
            "training.checkpoint_every_episodes": str(every), "training.stop_when": "null"}
    argv = [sys.executable, "-m", "tether", "run", "--config", config, "--run-dir", str(run_dir)]
    for key, value in sets.items():
        argv += ["--set", f"{key}={value}"]
    return supervise(argv, budget_s, run_dir, log, past_trigger=margin * every)


def supervise(argv: list[str], budget_s: float, run_dir: Path, log: Path,
              past_trigger: int | None) -> Training:
    """Run ``argv`` until the budget or its end, or (``past_trigger`` given) until that many
    episodes were recorded after the training window first reached TARGET."""
    start = time.time()
    with log.open("a") as stderr:
        process = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=stderr, stderr=stderr,
                                   start_new_session=True, preexec_fn=ending_with_this_process())
    stopped_by = "budget"
    try:  # its own session, so a Ctrl-C here reaches it only through _stop
        while time.time() - start < budget_s:
            if process.poll() is not None:
                stopped_by = "end of run" if process.returncode == 0 else f"exit {process.returncode}"
                break
            if past_trigger is not None and trigger_passed(run_dir, past_trigger):
                stopped_by = "training window ≥ 90 %"
                break
            time.sleep(POLL_S)
    finally:
        seconds = time.time() - start
        _stop(process)
    written = {e["episodes"]: e["time"] - start
               for e in read_events(run_dir) if e["event"] == "checkpoint"}
    return Training(run_dir, seconds, stopped_by, read_records(run_dir), written)


def trigger_passed(run_dir: Path, past_trigger: int) -> bool:
    if not (run_dir / "episodes.jsonl").exists():
        return False
    rates = window_rates(read_records(run_dir))
    first = next((i + 1 for i, rate in enumerate(rates) if rate is not None and rate >= TARGET),
                 None)
    return first is not None and len(rates) >= first + past_trigger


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


def steadiness(training: Training, after: int, span: int, episodes: int,
                log: Path) -> dict[str, Any]:
    """Resume the run to ``span`` episodes past checkpoint ``after`` and validate every
    checkpoint after it; the share at TARGET says whether the first success lasted."""
    argv = [sys.executable, "-m", "tether", "run", "--resume", str(training.run_dir),
            "--set", f"episodes.count={after + span}"]
    print(f"  steadiness: resuming to episode {after + span}", flush=True)
    extended = supervise(argv, float("inf"), training.run_dir, log, past_trigger=None)
    trained = load_config(training.run_dir / "config.yaml")
    rates = {}
    for count in sorted(c for c in checkpoints(training.run_dir) if after < c <= after + span):
        checkpoint = training.run_dir / CHECKPOINT_DIR / f"episode-{count:05d}.pt"
        rates[count] = validate(checkpoint, trained, episodes)["success_rate"]
    return {"after": after, "episodes": span, "stopped_by": extended.stopped_by,
            **steady_share(rates)}


def checkpoints(run_dir: Path) -> list[int]:
    """Episodes held by each model checkpoint in the run directory."""
    return [int(path.stem.removeprefix("episode-"))
            for path in (run_dir / CHECKPOINT_DIR).glob("episode-*.pt")]


def steady_share(rates: dict[int, float]) -> dict[str, Any]:
    """How many of the validated checkpoints (episodes -> success rate) are at TARGET."""
    at_target = sum(rate >= TARGET for rate in rates.values())
    return {"checkpoints": len(rates), "at_target": at_target,
            "share": at_target / len(rates) if rates else None,
            "validation": {str(count): rate for count, rate in rates.items()}}


def seed_summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and range over one method and mode's seeds; a seed that did not reach the
    target counts as slower than any that did (infinite), so the median is None when at most
    half reached it."""
    def spread(key: str) -> dict[str, float | None]:
        values = sorted(r[key] if r["reached"] else float("inf") for r in results)
        finite = [v for v in values if v != float("inf")]
        median = statistics.median(values)
        return {"median": None if median == float("inf") else median,
                "min": finite[0] if finite else None,
                "max": None if values[-1] == float("inf") else values[-1]}

    shares = [r["steadiness"]["share"] for r in results
              if r.get("steadiness") and r["steadiness"]["share"] is not None]
    return {"method": results[0]["method"], "mode": results[0]["mode"],
            "seeds": [r["seed"] for r in results],
            "reached": sum(r["reached"] for r in results),
            **{key: spread(key) for key in ("minutes", "episodes", "env_ticks")},
            "steadiness": statistics.median(shares) if shares else None}


def baseline_validation(episodes: int) -> float:
    summary = evaluate({"policy": "baseline", "episodes.count": episodes, "episodes.robots": 4,
                        "episodes.scenario": "open", "episodes.seed_stream": "validation"})
    return summary["success_rate"]


def measure(method: str, mode: str, seed: int, budget_s: float, episodes: int,
            steady_episodes: int, scratch: Path) -> dict:
    config = config_path(method, mode)
    every, margin = CHECKPOINT_EVERY[mode], margin_checkpoints(config)
    name = f"{method}-{mode}-seed{seed}"
    log = scratch / f"{name}.log"
    print(f"{method} {mode} seed {seed}: training ({config}, budget {budget_s / 60:.0f} min)",
          flush=True)
    training = train(config, every, margin, budget_s, scratch / name, log, seed)
    print(f"  stopped by {training.stopped_by} after {training.seconds / 60:.1f} min, "
          f"{len(training.records)} episodes", flush=True)
    result = {"method": method, "mode": mode, "seed": seed, "config": config,
              "budget_min": budget_s / 60, "trained_min": round(training.seconds / 60, 1),
              "stopped_by": training.stopped_by, "episodes_trained": len(training.records),
              "checkpoint_every": every, "margin_checkpoints": margin,
              **first_validated(training, episodes)}
    if steady_episodes and result["reached"]:
        result["steadiness"] = steadiness(training, result["episodes"], steady_episodes,
                                          episodes, log)
        print(f"  steadiness: {result['steadiness']['at_target']} of "
              f"{result['steadiness']['checkpoints']} later checkpoints at {TARGET:.0%}",
              flush=True)
    return result


def _span(spread: dict[str, float | None], unit: str = "") -> str:
    """'median (min-max)'; '-' for a median not reached, '>' for a maximum not reached."""
    def number(value: float | None) -> str:
        return "-" if value is None else f"{value:,.1f}" if unit == "min" else f"{value:,.0f}"

    high = "not reached" if spread["max"] is None else number(spread["max"])
    return f"{number(spread['median'])} ({number(spread['min'])}-{high})"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", default=["ddqn"],
                        choices=["dqn", "ddqn", "ddpg", "td3"])
    parser.add_argument("--modes", nargs="+", default=["throughput"],
                        choices=sorted(CONFIGS))
    parser.add_argument("--budget-min", type=float, default=30.0, help="training wall-clock cap")
    parser.add_argument("--seeds", type=int, default=3,
                        help="training seeds per method and mode (default 3)")
    parser.add_argument("--first-seed", type=int, default=0,
                        help="the first of them (default 0): --first-seed 1 --seeds 2 trains 1 and 2")
    parser.add_argument("--steadiness-episodes", type=int, default=0, metavar="K",
                        help="resume each run that reached the target to K episodes past it "
                             "and validate every later checkpoint (0: off)")
    parser.add_argument("--validation-episodes", type=int, default=20)
    parser.add_argument("--out", type=Path, help="also write the results here as JSON, after each seed")
    parser.add_argument("--quick", action="store_true", help="a 2-minute budget, one seed")
    args = parser.parse_args(argv)
    if args.seeds < 1 or args.first_seed < 0 or args.steadiness_episodes < 0:
        parser.error("--seeds must be at least 1, --first-seed and --steadiness-episodes at "
                     "least 0")
    missing = [config_path(m, mode) for m in args.methods for mode in args.modes
               if not Path(config_path(m, mode)).is_file()]
    if missing:
        parser.error(f"no such config: {', '.join(missing)}")
    budget_s = 120.0 if args.quick else args.budget_min * 60
    seeds = range(args.first_seed, args.first_seed + (1 if args.quick else args.seeds))
    made_by = provenance()  # the code that runs, taken before anything can change under it
    print(f"tether time to {TARGET:.0%} validation success: open arena, 4 robots, "
          f"{args.validation_episodes} validation episodes a checkpoint")
    baseline = baseline_validation(args.validation_episodes)
    print(f"baseline (fixed controller) on the same validation seeds: {baseline:.0%}")
    cells = [(method, mode) for method in args.methods for mode in args.modes]
    results: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="tether-ttt-") as scratch:
        for method, mode in cells:
            for seed in seeds:
                results.append(measure(method, mode, seed, budget_s, args.validation_episodes,
                                       args.steadiness_episodes, Path(scratch)))
                if args.out:  # each seed as it lands: a bench that dies later keeps it
                    write_results(args.out, made_by, baseline, seeds, cells, results,
                                  complete=len(results) == len(cells) * len(seeds))
    print(f"\n{'method':6s} {'mode':10s} {'seed':>4s} {'reached':>8s} {'minutes':>8s} "
          f"{'episodes':>9s} {'env ticks':>10s} {'steady':>7s} {'stopped by':>24s}")
    for r in results:
        reached = "yes" if r["reached"] else "no"
        minutes = f"{r['minutes']:.1f}" if r["reached"] else f"> {r['trained_min']:.0f}"
        episodes = r["episodes"] if r["reached"] else r["episodes_trained"]
        ticks = f"{r['env_ticks']:,}" if r["reached"] else "-"
        share = r.get("steadiness", {}).get("share")
        steady = "-" if share is None else f"{share:.0%}"
        print(f"{r['method']:6s} {r['mode']:10s} {r['seed']:4d} {reached:>8s} {minutes:>8s} "
              f"{episodes:>9} {ticks:>10s} {steady:>7s} {r['stopped_by']:>24s}")
    summaries = summarise(cells, results)
    print(f"\nmedian (range) over seeds {seeds.start}..{seeds.stop - 1}:")
    for s in summaries:
        steady = "" if s["steadiness"] is None else f", steadiness {s['steadiness']:.0%}"
        print(f"{s['method']:6s} {s['mode']:10s} reached {s['reached']}/{len(s['seeds'])}: "
              f"{_span(s['minutes'], 'min')} min, {_span(s['episodes'])} episodes, "
              f"{_span(s['env_ticks'])} env ticks{steady}")
    medians = {(s["method"], s["mode"]): s["minutes"]["median"] for s in summaries}
    for method in args.methods:
        paper, throughput = medians.get((method, "paper")), medians.get((method, "throughput"))
        if paper is not None and throughput is not None:
            print(f"{method}: paper mode takes {paper / throughput:.2f}x the time of "
                  "throughput mode (medians)")


def summarise(cells: list[tuple[str, str]], results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One seed summary per (method, mode) that has results."""
    return [seed_summary(done) for cell in cells
            if (done := [r for r in results if (r["method"], r["mode"]) == cell])]


def write_results(out: Path, made_by: dict[str, Any], baseline: float, seeds: range,
                  cells: list[tuple[str, str]], results: list[dict[str, Any]],
                  complete: bool) -> None:
    """The results file: ``complete`` false while seeds are still to come."""
    write_text_atomically(out, json.dumps(
        {"provenance": made_by, "baseline_validation": baseline, "target": TARGET,
         "seeds": list(seeds), "complete": complete, "summary": summarise(cells, results),
         "results": results}, indent=2) + "\n")


if __name__ == "__main__":
    main()
