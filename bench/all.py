"""`make bench`: every benchmark in turn, then one table of the throughput targets.

Each benchmark prints its own figures and ratios, one after the other.

    python -m bench.all [--quick]

The table gives each target, the figure reached, a baseline measured in the same run and their
ratio: the end-to-end and paper-mode figures against the commit before the throughput work
(``bench.startup_bench.BASELINE``, checked out in a temporary git worktree and measured taking
turns with this tree), the end-to-end rate also against the simulator alone, the protocol's
overhead over a bare ZeroMQ echo of the same frames against version 1's, and the start-up
against the baseline commit's. The full run takes them from the benches that print them (the
scaling bench given the baseline worktree, the start-up bench, the protocol bench's round trips)
rather than measuring them a second time; ``--quick`` prints the table alone, from shorter
measurements.

The time-to-target bench runs its default, the throughput target's own case (DDQN in throughput
mode, a 30-minute budget); every method in both modes is `python -m bench.time_to_target
--methods dqn ddqn ddpg td3 --modes throughput paper`, hours on a 2-core machine."""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

from bench import (
    checkpoint_bench,
    fuzz_bench,
    protocol_bench,
    scaling_bench,
    sim_bench,
    startup_bench,
    tick_profile,
    time_to_target,
    training_bench,
    trees,
    update_bench,
)

FUZZ_SHORT = ["--messages", "5000", "--episodes", "10", "--pool", "500", "--sim-messages", "1000"]
"""The fuzz bench's short form; `python -m bench.fuzz_bench` alone sends 1,000,000."""


@dataclass(frozen=True)
class Row:
    """One target of the table: ``reached`` against ``baseline``, which ``against`` names."""

    target: str
    reached: float
    baseline: float
    against: str
    met: bool | None  # None: the issue sets no figure (start-up)
    unit: str


Figures = tuple[dict[str, dict[str, float]], dict[str, dict[str, float]], dict[int, dict[str, float]]]
"""The table's measurements: end to end (``scaling_bench.end_to_end``), start-up
(``startup_bench.startup_figures``) and round trips (``protocol_bench.round_trip_figures``)."""


def every_bench() -> Figures:
    """Run every benchmark in full; the table's figures are those the three benches printed."""
    printed = {}
    with trees.worktree(startup_bench.BASELINE) as before:
        for bench, args in ((sim_bench, []), (protocol_bench, []), (update_bench, []),
                            (startup_bench, []), (training_bench, []), (tick_profile, []),
                            (scaling_bench, ["--baseline-tree", str(before)]),
                            (checkpoint_bench, []), (fuzz_bench, FUZZ_SHORT), (time_to_target, [])):
            print(f"\n== {bench.__name__} ==", flush=True)
            printed[bench] = bench.main(args)
    return printed[scaling_bench], printed[startup_bench], printed[protocol_bench]


def quick_figures() -> Figures:
    """The table's figures alone, from shorter measurements."""
    with trees.worktree(startup_bench.BASELINE) as before:
        sources = {"now": trees.ROOT, "before": before}
        ends = scaling_bench.end_to_end(sources, quick=True, repeats=1)
        starts = startup_bench.startup_figures(sources, runs=2)
    return ends, starts, protocol_bench.round_trip_figures(quick=True)


def target_rows(ends: dict[str, dict[str, float]], starts: dict[str, dict[str, float]],
                trips: dict[int, dict[str, float]]) -> list[Row]:
    """Every target's figure against its baseline."""
    now, old = ends["now"], ends["before"]
    rows = [
        Row("end to end, E=64: >= 150,000 robot-ticks/s", now["eval"], old["eval"],
            "before", now["eval"] >= 150_000, "robot-ticks/s"),
        Row("end to end >= 0.7x the simulator alone", now["eval"], now["sim_alone"],
            "simulator alone", now["eval"] >= 0.7 * now["sim_alone"], "robot-ticks/s"),
    ]
    for envs, limit in ((1, 30), (64, 60)):
        us = trips[envs]
        rows.append(Row(f"protocol overhead over bare echo, E={envs}: <= {limit} µs",
                        us["v2 overhead"], us["v1 overhead"], "protocol v1", us["v2 overhead"] <= limit,
                        "µs"))
    for name, floor in (("dqn", 1000), ("td3", 150)):
        key = f"paper_{name}"
        rows.append(Row(f"paper mode {name.upper()}: >= {floor:,} ticks/s", now[key], old[key],
                        "before", now[key] >= floor, "ticks/s"))
    first = "first episode"
    rows.append(Row("start-up: tether eval to its first episode", starts["now"][first],
                    starts["before"][first], "before", None, "s"))
    return rows


def print_table(rows: list[Row]) -> None:
    print(f"{'target':48s} {'reached':>12s} {'baseline':>12s} {'(which)':>16s} {'ratio':>6s} "
          f"{'met':>4s}")
    for row in rows:
        digits = 2 if row.unit == "s" else 1 if row.unit == "µs" else 0
        met = "—" if row.met is None else "yes" if row.met else "no"
        print(f"{row.target:48s} {row.reached:12,.{digits}f} {row.baseline:12,.{digits}f} "
              f"{row.against:>16s} {row.reached / row.baseline:6.2f} {met:>4s}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="the table alone, from shorter measurements")
    quick = parser.parse_args(argv).quick
    started = time.monotonic()
    figures = quick_figures() if quick else every_bench()
    print(f"\n== targets (baseline = {startup_bench.BASELINE}, measured in this run"
          f"{', quick' if quick else ''}) ==", flush=True)
    print_table(target_rows(*figures))
    print(f"bench.all{' --quick' if quick else ''}: {(time.monotonic() - started) / 60:.1f} min")


if __name__ == "__main__":
    main()
