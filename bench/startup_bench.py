"""From `tether eval` to the first Step: where start-up goes, against a baseline commit.

    python -m bench.startup_bench [--quick] [--baseline REV]

Runs `python -m tether eval --policy baseline --robots 4 --episodes 1` several times and reads
its phases from the run's own events, t = 0 when the command starts:
  * learner up: the learner's ``started`` event (the CLI, the config, the learner process and
    its imports);
  * simulator joined: the ``joined`` event (the simulator process, started once the learner has
    bound, its imports, the Hello);
  * first episode: when the learner handed out the episode, whose first Step follows (the
    episode's end less its ``wall_s``);
  * exit: the command's end, the episode and the shutdown included;
and, apart, each process's imports alone (``python -c "import ..."``, the interpreter's own start
included). With ``--baseline REV`` the same runs at REV too, from a git worktree in a temporary
directory run with this interpreter (Python puts the working directory first on the path),
alternating with this tree's, printed side by side with the ratio. Medians.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.trees import ROOT, medians_in_turns, worktree

BASELINE = "0bb5200"
"""The commit before the start-up work (torch imported by every learner)."""
EVAL = ["-m", "tether", "eval", "--policy", "baseline", "--robots", "4", "--episodes", "1"]
IMPORTS = {"CLI": "import tether.cli", "learner": "import learner.run",
           "simulator": "import sim_server.client"}
PHASES = ("learner up", "simulator joined", "first episode", "exit")


def eval_phases(tree: Path) -> dict[str, float]:
    """Seconds from the start of one `tether eval` to each phase, run from ``tree``."""
    with tempfile.TemporaryDirectory(prefix="tether-startup-") as scratch:
        run_dir = Path(scratch) / "eval"
        start = time.time()
        subprocess.run([sys.executable, *EVAL, "--run-dir", str(run_dir)], cwd=tree, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        end = time.time()
        events = {e["event"]: e["time"] for e in map(json.loads, (run_dir / "events.jsonl").open())}
        episode = json.loads((run_dir / "episodes.jsonl").read_text().splitlines()[0])
        first = events["left"] - episode["wall_s"]
        return dict(zip(PHASES, (events["started"] - start, events["joined"] - start,
                                 first - start, end - start), strict=True))


def import_s(tree: Path, statement: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", statement], cwd=tree, check=True)
    return time.perf_counter() - start


def measure(tree: Path) -> dict[str, float]:
    """One sample of every figure: the eval's phases and each process's imports."""
    figures = eval_phases(tree)
    figures |= {f"import {name}": import_s(tree, stmt) for name, stmt in IMPORTS.items()}
    return figures


def startup_figures(trees: dict[str, Path], runs: int) -> dict[str, dict[str, float]]:
    """Median seconds of every figure for each named source tree, the trees taking turns."""
    return medians_in_turns(trees, measure, runs)


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    """Print the phases; return them (``startup_figures``), for bench.all."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 runs each instead of 7")
    parser.add_argument("--baseline", default=BASELINE,
                        help=f"commit to compare with (default {BASELINE}); 'none' for none")
    args = parser.parse_args(argv)
    baseline = None if args.baseline == "none" else args.baseline
    runs = 3 if args.quick else 7
    with contextlib.ExitStack() as stack:
        trees = {"now": ROOT}
        if baseline is not None:
            trees["before"] = stack.enter_context(worktree(baseline))
        result = startup_figures(trees, runs)
    print(f"tether start-up: `tether eval --policy baseline --robots 4 --episodes 1`, seconds from "
          f"its start, medians of {runs}" + (f"; before = {baseline}" if baseline else ""))
    print(f"{'phase':24s} {'now':>7s}" + (f" {'before':>7s} {'now/before':>11s}" if baseline else ""))
    for key, now in result["now"].items():
        line = f"{key:24s} {now:7.2f}"
        if baseline:
            before = result["before"][key]
            line += f" {before:7.2f} {now / before:11.2f}"
        print(line)
    return result


if __name__ == "__main__":
    main()
