"""What a study's units took against what the model planned for them (results.json's ``cost``,
report.md's Cost section), so that the estimate `--dry-run` gives can be checked against the
study's own record.

Per kind of unit, the model's estimate of the units done (from the study file's rates alone, so
anyone can recompute it), their summed wall seconds from events.jsonl, and the ratio; what is
left, from the model and rescaled by that ratio as `--dry-run --out` does; and the wall time:
the span from the first ``started`` to the last ``done``, and the busy time within it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tether.study.estimate import Planned, hours, measured_scale, plan, spent, wall_s
from tether.study.results import held_out, read_events, tested, trained
from tether.study.spec import Cell, Study

KINDS = ("train", "test", "record", "holdout")
ENDS = ("done", "retry", "failed")
"""Events that end a unit's run."""


def cost(out: Path, study: Study, found: list[Cell], cpus: int) -> dict[str, Any]:
    """The ``cost`` section of results.json for study directory ``out`` on ``cpus`` CPUs."""
    units = plan(out, study, found)
    left = [u for u in units if not made(out, study, u)]
    sums = spent(out, out, study, found)
    scale = measured_scale(out, out, study, found)
    kinds = {}
    for kind in KINDS:
        done, actual, estimated = sums.get(kind, (0, 0.0, 0.0))
        mine = [u for u in left if u.kind == kind]
        kinds[kind] = {"done": done, "estimate_s": estimated, "actual_s": actual,
                       "ratio": scale.get(kind), "left": len(mine),
                       "left_estimate_s": wall_s(mine, 1), "left_rescaled_s": wall_s(mine, 1, scale)}
    span, busy = wall_time(read_events(out))
    return {"cpus": cpus, "kinds": kinds, "span_s": span, "busy_s": busy,
            "plan_wall_s": wall_s(units, cpus), "left_wall_s": wall_s(left, cpus, scale)}


def made(out: Path, study: Study, unit: Planned) -> bool:
    """Whether study directory ``out`` holds what the planned unit makes."""
    if unit.point is None:
        return trained(out, unit.cell) is not None
    if unit.kind == "holdout":
        return held_out(out, study, unit.cell, unit.point) is not None
    return tested(out, unit.cell, unit.point) is not None


def wall_time(events: list[dict[str, Any]]) -> tuple[float, float]:
    """Seconds from the first ``started`` to the last ``done``, and of those the seconds in
    which some unit ran (its ``started`` to its ``done``, ``retry`` or ``failed``): the gaps
    between the driver's runs are in the first, not the second. A start with no end (its driver
    was stopped) counts in neither."""
    runs, open_at = [], {}
    for event in sorted(events, key=lambda e: e["time"]):
        if event["event"] == "started":
            open_at[event["unit"]] = event["time"]
        elif event["event"] in ENDS and event["unit"] in open_at:
            runs.append((open_at.pop(event["unit"]), event["time"], event["event"] == "done"))
    finished = [end for _, end, done in runs if done]
    if not finished:
        return 0.0, 0.0
    span = max(finished) - min(start for start, _, _ in runs)
    busy, reached = 0.0, float("-inf")
    for start, end, _ in sorted(runs):
        busy += max(0.0, end - max(start, reached))
        reached = max(reached, end)
    return span, busy


def table(summary: dict[str, Any]) -> list[str]:
    """report.md's Cost section from results.json's ``cost``."""
    lines = ["## Cost", "",
             "Per kind of unit: the `--dry-run` model's estimate (the study file's `estimate:` "
             "rates, unscaled) of the units done, what they took (wall seconds summed from "
             "events.jsonl) and the ratio; the units left, as the model plans them and rescaled "
             "by that ratio (docs/study.md, Cost).", "",
             "| unit | done | estimated | actual | actual ÷ estimated | left | left, estimated "
             "| left, rescaled |", "|---|---|---|---|---|---|---|---|"]
    for kind, entry in summary["kinds"].items():
        ratio = entry["ratio"]
        done = ([str(entry["done"]), hours(entry["estimate_s"]), hours(entry["actual_s"]),
                 f"{ratio:.2f}"] if entry["done"] else ["none done", "—", "—", "—"])
        left = ([hours(entry["left_estimate_s"]),
                 hours(entry["left_rescaled_s"]) if ratio else "not measured"]
                if entry["left"] else ["—", "—"])
        lines.append(f"| {kind} | " + " | ".join([*done, str(entry["left"]), *left]) + " |")
    cpus = summary["cpus"]
    return lines + ["", f"Wall time so far: {hours(summary['busy_s'])} with units running, over a "
                    f"span of {hours(summary['span_s'])} from the first unit's start to the last "
                    "one's end (the span counts the gaps between the driver's runs). The whole "
                    f"study as `--dry-run` plans it: {hours(summary['plan_wall_s'])} on {cpus} "
                    f"CPUs; what is left, rescaled: {hours(summary['left_wall_s'])} on {cpus} CPUs, "
                    f"so about {hours(summary['busy_s'] + summary['left_wall_s'])} in all.", ""]
