"""`make run`: a first run that learns — train, stop at the target, test, plot, make a video.

    python -m tether.first_run [--config configs/dqn-fast.yaml] [--test-episodes 100]
                               [--run-dir D]

Trains with the config (its ``training.stop_when`` ends the run at the first checkpoint that
validates at its target), then tests the model it stopped at — or, if it never stopped, the best
of its last checkpoints on validation seeds (`tether select`) — greedily on the fixed test
seeds, draws the learning curves and renders the first test episode as a GIF. Each step is the
code of its `tether` subcommand; the last lines say what came out and where.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from learner.config import LEARNING_POLICIES, ConfigError, load_config
from learner.records import read_events
from learner.run_dir import CHECKPOINT_DIR, SUMMARY_FILE, new_run_dir
from tether.cli import guarded
from tether.evaluate import (
    BEST_FILE,
    checkpoint_overrides,
    evaluate,
    record,
    select_best,
    trained_episodes,
)
from tether.launch import run_experiment
from tether.plot import plot_run
from tether.replay import render_episode

SELECT_LAST = 3
"""Checkpoints `tether select` tries when the run ended without stopping early."""
SELECT_EPISODES = 20
TEST_SIMS = 2
"""Simulator processes of the test: the greedy policy costs the learner little, so the
simulators can have both cores of a small machine."""


def first_run(config_path: str, run_dir: Path, test_episodes: int) -> dict:
    """Train, test, plot and render; returns what the closing lines print."""
    started = time.monotonic()
    trained = load_config(config_path)
    if trained.policy not in LEARNING_POLICIES:
        raise ConfigError(f"{config_path}: policy {trained.policy} learns nothing; give a config "
                          f"that trains ({' | '.join(LEARNING_POLICIES)})")
    run_experiment(config_path, {}, run_dir)
    trained_s = time.monotonic() - started
    model = _stopping_model(run_dir)
    test = checkpoint_overrides(model, trained.world, trained_episodes(trained), test_episodes,
                                "test", **{"sims.processes": TEST_SIMS})
    print(f"tether run: testing {model} on {test_episodes} test episodes", file=sys.stderr,
          flush=True)
    summary = evaluate(test, run_dir=run_dir / "test")
    tested_s = time.monotonic() - started
    curves = run_dir / "curves.png"
    plot_run([run_dir], curves)
    log = record(test, None, run_dir / "video", 1)
    video = run_dir / "episode-0.gif"
    render_episode(log, 0, video)
    return {"model": model, "summary": summary, "trained_s": trained_s, "tested_s": tested_s,
            "total_s": time.monotonic() - started, "curves": curves, "log": log, "video": video}


def _stopping_model(run_dir: Path) -> Path:
    """The checkpoint the run stopped at, or else the best of its last ones on validation."""
    stops = [e for e in read_events(run_dir) if e["event"] == "stopped_early"]
    if stops:
        return run_dir / CHECKPOINT_DIR / stops[-1]["model"]
    print(f"tether run: the run did not stop early; selecting among its last {SELECT_LAST} "
          "checkpoints", file=sys.stderr, flush=True)
    select_best(run_dir, SELECT_EPISODES, last=SELECT_LAST)
    return run_dir / BEST_FILE


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tether.first_run",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/dqn-fast.yaml")
    parser.add_argument("--test-episodes", type=int, default=100)
    parser.add_argument("--run-dir", type=Path)
    args = parser.parse_args(argv)
    if args.test_episodes < 1:
        parser.error(f"--test-episodes must be >= 1, got {args.test_episodes}")
    return guarded(parser.prog, lambda: _first_run_and_report(args))


def _first_run_and_report(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    if args.run_dir is not None and args.run_dir.exists():
        raise FileExistsError(f"{args.run_dir} exists; choose another --run-dir")
    run_dir = args.run_dir or new_run_dir(Path(config.runs_dir), config.name)
    done = first_run(args.config, run_dir, args.test_episodes)
    summary = done["summary"]
    print(f"\nTrained {done['model'].relative_to(run_dir)} in {done['trained_s'] / 60:.1f} min; "
          f"tested on {summary['episodes']} test episodes: success rate "
          f"{summary['success_rate']:.1%} ({summary['successes']}/{summary['episodes']}), "
          f"{done['tested_s'] / 60:.1f} min in all.")
    print(f"  run directory  {run_dir}")
    print(f"  curves         {done['curves']}   (tether plot {run_dir})")
    print(f"  video          {done['video']}   (tether replay render {done['log']} "
          f"--episode 0 --out F.gif)")
    print(f"  test summary   {run_dir / 'test' / SUMMARY_FILE}")
    print(f"  wall time      {done['total_s'] / 60:.1f} min with the plot and the video")
    return 0


if __name__ == "__main__":
    sys.exit(main())
