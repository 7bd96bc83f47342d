"""The report's held-out section: each held-out model's test rate beside its rate on the
held-out stream (Study.holdout), the episodes no run, selection or tuning of the study played.

The test seeds are fixed and public, and every model of the study is tested on them; a stream
of a seed nobody trained, validated or tuned on says whether those seeds flatter the models.
Both rates carry their 95 % Wilson interval over their own episodes; the held-out one, of
fewer episodes, is the wider, so the section counts the test rates that fall inside it.
"""

from __future__ import annotations

import statistics
from typing import Any

from tether.study.results import HOLDOUT_KEY, wilson_interval
from tether.study.spec import Cell, Study
from tether.study.words import kind_words, percent, point_words


def table(study: Study, found: list[Cell], rows: list[dict[str, Any]]) -> list[str]:
    """The section's lines; none where the study holds nothing out."""
    plan = study.holdout
    if plan is None:
        return []
    by_point = {(r["cell"], r["point"]): r for r in rows}
    lines, gaps, inside = [], [], 0
    for cell in (c for c in found if c.held_out(study)):
        for point, _, _ in cell.points:
            row = by_point.get((cell.name, point.name))
            held = row and row.get(HOLDOUT_KEY)
            if not held:
                continue
            low, high = wilson_interval(held["successes"], held["episodes"])
            gap = (held["success_rate"] - row["success_rate"]) * 100
            gaps.append(gap)
            inside += low <= row["success_rate"] <= high
            tested = percent(row["success_rate"], row["ci95_low"], row["ci95_high"])
            lines.append(f"| {cell.method.upper()}, {kind_words(study, cell.kind)}, seed "
                         f"{cell.seed} | {point_words(point)} | {tested} "
                         f"| {percent(held['success_rate'], low, high)} | {gap:+.1f} |")
    seeds = ", ".join(map(str, plan.seeds))
    head = ["## The held-out stream", "",
            f"The models of training seed{'s' if len(plan.seeds) > 1 else ''} {seeds} at every "
            f"test point, on {plan.episodes} episodes of the validation stream of run seed "
            f"{plan.stream_seed}: episodes that no training run (its early stop), no selection "
            "and no tuning of this study played, beside their rate on the test seeds. Each rate "
            "has its 95 % Wilson interval over its own episodes (docs/study.md, The held-out "
            "stream). Every model plays the same held-out episodes at a point, as it plays the "
            "same test episodes, so where those episodes are harder or easier than the test's, "
            "all models' differences move together.", ""]
    if not lines:
        return [*head, "No model is measured on it yet.", ""]
    summary = (f"{len(gaps)} points: the test rate lies inside the held-out rate's interval (the "
               f"wider, of fewer episodes) at {inside}; held-out − test has median "
               f"{statistics.median(gaps):+.1f} points, from {min(gaps):+.1f} to {max(gaps):+.1f}.")
    return [*head, summary, "",
            "| model | test point | test seeds [95 %] | held-out stream [95 %] | held-out − test |",
            "|---|---|---|---|---|", *lines, ""]
