"""One greedy validation of a model against a baseline commit: what model selection costs.

    python -m bench.validation_bench [--checkpoint models/dqn-fast-open-4.pt] [--episodes 20]
                                     [--rounds 3] [--busy N] [--baseline REV]

Runs `tether eval --checkpoint C --seed-stream validation --episodes N --robots 4`, what
`tether select` and the early stop run for each checkpoint, in this tree and at REV (a git
worktree in a temporary directory, run with this interpreter), taking turns, and prints each
tree's median wall time, their ratio, and whether the two evaluations ended alike (success rate,
mean ticks, mean return): a faster validation must act as the slower one did. ``--busy N``
keeps N other processes spinning on the CPU meanwhile, as another job on the machine would (a
second validation, a training run, a study's next model): how a validation shares the cores is
what its learner's torch threads change.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from bench.trees import ROOT, medians_in_turns, worktree
from tether.evaluate import EVAL_FILE

BASELINE = "9439253"
"""The last commit whose evaluation learners ran torch on every core rather than on
`training.torch_threads`."""
OUTCOME = ("success_rate", "mean_ticks", "mean_return")


def validation_figures(tree: Path, checkpoint: Path, episodes: int) -> dict[str, float]:
    """Wall seconds of one validation run from ``tree``, and how it ended."""
    with tempfile.TemporaryDirectory(prefix="tether-validation-") as scratch:
        run_dir = Path(scratch) / "eval"
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "tether", "eval", "--checkpoint", str(checkpoint),
                        "--seed-stream", "validation", "--episodes", str(episodes),
                        "--robots", "4", "--run-dir", str(run_dir)],
                       cwd=tree, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall_s = time.perf_counter() - start
        summary = json.loads((run_dir / EVAL_FILE).read_text())
    return {"wall_s": wall_s} | {key: summary[key] for key in OUTCOME}


@contextlib.contextmanager
def busy_processes(count: int) -> Iterator[None]:
    """``count`` processes that keep a core busy each, until the block ends."""
    spinning = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        yield
    finally:
        for process in spinning:
            process.kill()
            process.wait()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=ROOT / "models" / "dqn-fast-open-4.pt")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--busy", type=int, default=0, metavar="N",
                        help="processes spinning beside the validations")
    parser.add_argument("--baseline", default=BASELINE)
    args = parser.parse_args(argv)
    checkpoint = args.checkpoint.resolve()
    with worktree(args.baseline) as baseline, busy_processes(args.busy):
        figures = medians_in_turns({"this tree": ROOT, args.baseline: baseline},
                                   lambda tree: validation_figures(tree, checkpoint, args.episodes),
                                   args.rounds)
    ours, theirs = figures["this tree"], figures[args.baseline]
    print(f"validation of {checkpoint.name}, {args.episodes} episodes, median of {args.rounds}, "
          f"{args.busy} busy processes beside:")
    for name, row in figures.items():
        print(f"  {name:>10}: {row['wall_s']:6.1f} s  success {row['success_rate']:.2f}, "
              f"mean ticks {row['mean_ticks']:.1f}, mean return {row['mean_return']:.3f}")
    print(f"  ratio {args.baseline} / this tree: {theirs['wall_s'] / ours['wall_s']:.2f}x; "
          f"same outcome: {all(ours[key] == theirs[key] for key in OUTCOME)}")


if __name__ == "__main__":
    main()
