"""`make bench`: every benchmark, one after the other, each printing its figures and ratios."""

from __future__ import annotations

import sys

from bench import protocol_bench, sim_bench, training_bench, update_bench


def main() -> None:
    quick = ["--quick"] if "--quick" in sys.argv[1:] else []
    for bench in (sim_bench, protocol_bench, update_bench, training_bench):
        print(f"\n== {bench.__name__} ==", flush=True)
        bench.main(quick)


if __name__ == "__main__":
    main()
