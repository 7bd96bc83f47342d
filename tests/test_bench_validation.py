"""bench.validation_bench: both trees validate the same model on the same episodes, and the
bench says whether they ended alike."""

from __future__ import annotations

import time
from pathlib import Path

from bench import validation_bench


def test_the_bench_times_both_trees_and_compares_their_outcomes(capsys):
    validation_bench.main(["--episodes", "1", "--rounds", "1", "--baseline", "HEAD"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == ("validation of dqn-fast-open-4.pt, 1 episodes, median of 1, "
                        "0 busy processes beside:")
    ours, theirs = (line.split("s  ", 1)[1] for line in lines[1:3])
    assert ours == theirs  # HEAD acts as this tree does: the same success, ticks and return
    assert lines[3].startswith("  ratio HEAD / this tree: ") and lines[3].endswith("same outcome: True")


def test_the_busy_processes_spin_for_the_block_and_are_gone_after_it():
    before = set(_spinning())
    with validation_bench.busy_processes(2):
        # A child shows its own command line only once it has exec'd: wait for both.
        deadline = time.monotonic() + 30
        while len(during := set(_spinning()) - before) < 2:
            assert time.monotonic() < deadline, f"only {len(during)} of 2 spinning"
            time.sleep(0.01)
        assert len(during) == 2
    assert not during & set(_spinning())


def _spinning() -> list[int]:
    """Processes whose command line is busy_processes' loop."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if b"while True: pass" in (entry / "cmdline").read_bytes():
                    found.append(int(entry.name))
            except OSError:
                continue
    return found
