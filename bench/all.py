"""`make bench`: every benchmark, one after the other, each printing its figures and ratios.

The time-to-target bench runs its default, the throughput target's own case (DDQN in throughput
mode, a 30-minute budget); every method in both modes is `python -m bench.time_to_target
--methods dqn ddqn ddpg td3 --modes throughput paper`, hours on a 2-core machine."""

from __future__ import annotations

import sys

from bench import (
    checkpoint_bench,
    fuzz_bench,
    protocol_bench,
    scaling_bench,
    sim_bench,
    tick_profile,
    time_to_target,
    training_bench,
    update_bench,
)

FUZZ_SHORT = ["--messages", "5000"]
"""The fuzz bench's short form; `python -m bench.fuzz_bench` alone sends 100,000."""


def main() -> None:
    quick = ["--quick"] if "--quick" in sys.argv[1:] else []
    for bench, args in ((sim_bench, quick), (protocol_bench, quick), (update_bench, quick),
                        (training_bench, quick), (tick_profile, quick), (scaling_bench, quick),
                        (checkpoint_bench, quick), (fuzz_bench, [*FUZZ_SHORT, *quick]),
                        (time_to_target, quick)):
        print(f"\n== {bench.__name__} ==", flush=True)
        bench.main(args)


if __name__ == "__main__":
    main()
