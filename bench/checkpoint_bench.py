"""What a resume point costs: the replay journal's chunk against saving the whole memory.

    python -m bench.checkpoint_bench [--quick]

A full paper-size memory (10^6 transitions, TD3's continuous actions) receives one checkpoint
interval's worth of new transitions (10 episodes of ~1,500 ticks x 4 robots = 60,000); then,
in alternating rounds, times appending them as one journal chunk (what tether does) against
writing the whole filled memory (the simple alternative), and reports the ratio. Also times
rebuilding the whole memory from its chunks (what `--resume` does once).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from learner.atomic import write_atomically
from learner.replay import ReplayBuffer
from learner.replay_journal import ReplayJournal

INTERVAL = 60_000


def fill(replay: ReplayBuffer, n: int, rng: np.random.Generator) -> None:
    replay.add_batch(rng.normal(size=(n, 31)).astype(np.float32),
                     rng.uniform(-1, 1, (n, 2)).astype(np.float32),
                     rng.normal(size=n).astype(np.float32),
                     rng.normal(size=(n, 31)).astype(np.float32), rng.random(n) < 0.01,
                     rng.random(n) < 0.01)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 200,000-transition memory")
    args = parser.parse_args(argv)
    capacity = 200_000 if args.quick else 1_000_000
    rng = np.random.default_rng(0)
    replay = ReplayBuffer(capacity, (2,), np.float32)
    with tempfile.TemporaryDirectory(prefix="tether-bench-") as scratch:
        folder = Path(scratch)
        journal = ReplayJournal(folder / "replay", replay)
        for _ in range(capacity // INTERVAL):  # a journal as a long run leaves it
            fill(replay, INTERVAL, rng)
            journal.append()
            journal.prune()
        fill(replay, capacity % INTERVAL, rng)
        journal.append()
        rows = replay.newest(len(replay))
        times: dict[str, list[float]] = {"journal chunk": [], "whole memory": []}
        for _ in range(3):
            fill(replay, INTERVAL, rng)
            start = time.perf_counter()
            journal.append()
            journal.prune()
            times["journal chunk"].append(time.perf_counter() - start)
            start = time.perf_counter()
            write_atomically(folder / "whole.npz", lambda f: np.savez(f, **rows))
            times["whole memory"].append(time.perf_counter() - start)
        chunks = journal.chunks
        start = time.perf_counter()
        ReplayJournal(folder / "replay", ReplayBuffer(capacity, (2,), np.float32)).restore(
            chunks, replay.added)
        rebuild_s = time.perf_counter() - start
    chunk_s, whole_s = (statistics.median(t) for t in times.values())
    mb = sum(a.nbytes for a in rows.values()) / 1e6
    print(f"tether checkpoint bench: memory of {capacity:,} transitions ({mb:.0f} MB), "
          f"{INTERVAL:,} new per checkpoint")
    print(f"journal chunk   {chunk_s * 1e3:8.0f} ms")
    print(f"whole memory    {whole_s * 1e3:8.0f} ms   (journal is {whole_s / chunk_s:.1f}x faster)")
    print(f"rebuild on resume {rebuild_s * 1e3:6.0f} ms   ({len(chunks)} chunks)")


if __name__ == "__main__":
    main()
