"""bench.validation_bench: both trees validate the same model on the same episodes, and the
bench says whether they ended alike."""

from __future__ import annotations

from bench import validation_bench


def test_the_bench_times_both_trees_and_compares_their_outcomes(capsys):
    validation_bench.main(["--episodes", "1", "--rounds", "1", "--busy", "1", "--baseline", "HEAD"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == ("validation of dqn-fast-open-4.pt, 1 episodes, median of 1, "
                        "1 busy processes beside:")
    ours, theirs = (line.split("s  ", 1)[1] for line in lines[1:3])
    assert ours == theirs  # HEAD acts as this tree does: the same success, ticks and return
    assert lines[3].startswith("  ratio HEAD / this tree: ") and lines[3].endswith("same outcome: True")
