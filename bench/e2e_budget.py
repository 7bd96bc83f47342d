"""Where the wall time of the end-to-end evaluation goes, and the most lockstep serving could
reach with this simulator.

    python -m bench.e2e_budget [--repeats 3] [--quick]

Runs the issue's case, `tether eval --policy baseline --robots 4 --envs 64 --episodes 256`
(bench.scaling_bench.EVAL_ARGS), and splits its wall time with the learner's own clocks
(stats.json: ``serving_s``, ``waiting_s``):

- start-up and shut-down: the command's wall time outside the learner's serve loop;
- the learner's own work: serving minus waiting (decoding and checking Steps, the policy,
  accounting, Acts);
- the learner's waits for the simulator, of which the simulator's stepping is one part
  (``VecEnv.apply``'s CPU time at E = 64, 4 robots, measured alone in the same run and scaled to
  the eval's robot-ticks) and the rest the simulator's codec, its socket calls and the wake-ups
  of both processes.

The two processes take strict turns, so the parts add up to the wall time. The bounds printed
last are the rate if the learner's work and the start-up cost nothing, and if the simulator's
stepping were all that remained: the ceiling of this design, and the simulator alone.
"""

from __future__ import annotations

import argparse
import statistics

from bench.scaling_bench import timed_eval
from bench.sim_bench import throughput
from bench.trees import ROOT

PARTS = {
    "startup_s": "start-up and shut-down",
    "learner_s": "the learner's own work",
    "stepping_s": "the simulator stepping (VecEnv.apply)",
    "sim_rest_s": "the simulator's codec, sockets, wake-ups",
}


def one_round(quick: bool) -> dict[str, float]:
    """The parts of one eval's wall time, in seconds, and the rates they imply."""
    alone = throughput(64, 4, 15_000 if quick else 50_000, 3)["cpu"]
    wall, robot_ticks, stats = timed_eval(ROOT)
    stepping = robot_ticks / alone
    steps = stats["messages_in"]
    return {
        "wall_s": wall,
        "startup_s": wall - stats["serving_s"],
        "learner_s": stats["serving_s"] - stats["waiting_s"],
        "stepping_s": stepping,
        "sim_rest_s": stats["waiting_s"] - stepping,
        "steps": steps,
        "rate": robot_ticks / wall,
        "sim_alone": alone,
        "ceiling": robot_ticks / stats["waiting_s"],
    }


def budget(repeats: int, quick: bool = False) -> dict[str, float]:
    """The median of each figure over ``repeats`` rounds."""
    rounds = [one_round(quick) for _ in range(repeats)]
    return {key: statistics.median(r[key] for r in rounds) for key in rounds[0]}


def print_budget(figures: dict[str, float]) -> None:
    wall, steps = figures["wall_s"], figures["steps"]
    print(f"{'part of the wall time':44s} {'s':>8s} {'share':>7s} {'µs a Step':>10s}")
    for key, label in PARTS.items():
        seconds = figures[key]
        print(f"{label:44s} {seconds:8.2f} {seconds / wall:7.1%} {seconds / steps * 1e6:10.0f}")
    print(f"{'wall time of tether eval':44s} {wall:8.2f} {1:7.1%} {wall / steps * 1e6:10.0f}")
    alone = figures["sim_alone"]
    for label, rate in (("end to end", figures["rate"]),
                        ("ceiling: learner and start-up free", figures["ceiling"]),
                        ("the simulator alone", alone)):
        print(f"{label:44s} {rate:10,.0f} robot-ticks/s, {rate / alone:.2f}x the simulator alone")


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="one round, a shorter simulator bench")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    figures = budget(1 if args.quick else args.repeats, quick=args.quick)
    print_budget(figures)
    return figures


if __name__ == "__main__":
    main()
