"""bench.trees: the trees take turns in every round, and each figure is its own median."""

from __future__ import annotations

from pathlib import Path

from bench.trees import medians_in_turns


def test_trees_take_turns_and_each_figure_is_the_median_of_its_rounds():
    calls = []
    samples = {Path("a"): iter([{"x": 3.0, "y": 1.0}, {"x": 1.0, "y": 5.0}, {"x": 2.0, "y": 4.0}]),
               Path("b"): iter([{"x": 9.0, "y": 0.0}, {"x": 7.0, "y": 0.0}, {"x": 8.0, "y": 1.0}])}

    def measure(tree: Path) -> dict[str, float]:
        calls.append(tree.name)
        return next(samples[tree])

    figures = medians_in_turns({"now": Path("a"), "before": Path("b")}, measure, rounds=3)
    assert calls == ["a", "b", "a", "b", "a", "b"]
    assert figures == {"now": {"x": 2.0, "y": 4.0}, "before": {"x": 8.0, "y": 0.0}}
