"""report.md: every experiment's table with the paper's number beside ours, the figures, and
where each model came from. It is drawn from results alone (`tether study --report DIR`).

Every rate carries its 95 % Wilson interval over the test episodes, and every row names the
training config its model came from, so no figure of a faster variant passes for the paper's.
"""

from __future__ import annotations

import time
from functools import lru_cache
from pathlib import Path
from typing import Any

from learner.atomic import write_text_atomically
from tether.study import figures
from tether.study.estimate import cell_config
from tether.study.results import cell_dir
from tether.study.spec import KIND_PATTERN, Cell, Study, cells
from tether.study.store import paper_numbers

REPORT_FILE = "report.md"
TRAJECTORY_SHOWN = 2
"""Successes and failures drawn per method in a trajectory figure."""


def write_report(out: Path, study: Study, results: dict[str, Any]) -> None:
    paper = paper_numbers(out, study)
    found = cells(study)
    rows = results["rows"]
    lines = [f"# Study `{study.name}`", "",
             f"Drawn by `tether study` on {time.strftime('%Y-%m-%d %H:%M %Z')} from the results "
             f"in this directory. {_progress(found, results, study)}", ""]
    if paper.get("source"):
        lines += [f"The paper's numbers are from {paper['source']}. Ours are greedy test runs "
                  f"on the fixed test seeds ({study.test_episodes} episodes per point), each "
                  "with its 95 % Wilson interval; each row names the training config its model "
                  "came from.", ""]
    for name, experiment in study.experiments.items():
        lines += [f"## {name.replace('_', ' ').capitalize()}", ""]
        figure = _figure(out, study, name, experiment, rows)
        if figure:
            lines += [f"![{name}]({figure})", ""]
        lines += _table(study, found, name, experiment, rows, paper, results["cells"])
        if paper.get("findings", {}).get(name):
            lines += ["", f"The paper: {paper['findings'][name]}"]
        if experiment.record_episodes:
            lines += ["", *_trajectories(out, study, found, name, experiment, rows)]
        lines.append("")
    lines += _cell_table(found, results["cells"])
    lines += _provenance(results)
    write_text_atomically(out / REPORT_FILE, "\n".join(lines) + "\n")


def _progress(found: list[Cell], results: dict[str, Any], study: Study) -> str:
    statuses = [results["cells"][c.name]["status"] for c in found]
    points = sum(len(c.points) for c in found)
    return (f"{statuses.count('trained')} of {len(found)} cells trained, "
            f"{statuses.count('failed')} failed; {len(results['rows'])} of {points} test points "
            f"done.")


def _rate(row: dict[str, Any] | None) -> str:
    if row is None:
        return "not run yet"
    return (f"{row['success_rate'] * 100:.1f} % [{row['ci95_low'] * 100:.1f}, "
            f"{row['ci95_high'] * 100:.1f}]")


def _table(study: Study, found: list[Cell], name: str, experiment: Any,
           rows: list[dict[str, Any]], paper: dict[str, Any], cell_info: dict[str, Any]) -> list[str]:
    by_key = {(r["cell"], r["point"]): r for r in rows}
    published = {(p["method"], p["train"], p["test"]): p["value"]
                 for p in paper.get("success_pct", []) if p["experiment"] == name}
    chosen = [c for c in found if c.kind in experiment.train]
    points = []
    for cell in chosen:
        for point, asked, _ in cell.points:
            if name in asked and point.name not in points:
                points.append(point.name)
    header = ["model", "training"]
    for point in points:
        header.append(f"test {point}")
        if any(key[2] == point for key in published):
            header.append("paper")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for cell in chosen:
        status = cell_info[cell.name]["status"]
        label = cell_info[cell.name]["training_label"]
        cells_out = [f"{cell.method.upper()} {cell.kind}" + (f" seed {cell.seed}" if len(
            study.seeds) > 1 else ""), label]
        grid = {p.name for p, asked, _ in cell.points if name in asked}
        for point in points:
            row = by_key.get((cell.name, point))
            if point not in grid:
                cells_out.append("—")  # not a point this model is tested at here
            else:
                cells_out.append("failed" if row is None and status == "failed" else _rate(row))
            if any(key[2] == point for key in published):
                value = published.get((cell.method, cell.kind, point))
                cells_out.append("—" if value is None else f"{value:.1f} %")
        lines.append("| " + " | ".join(cells_out) + " |")
    return lines


def _figure(out: Path, study: Study, name: str, experiment: Any,
            rows: list[dict[str, Any]]) -> str | None:
    """The heat map for scalability, the bars for resilience; None for the others."""
    mine = [r for r in rows if name in r["experiments"]]
    kinds = [KIND_PATTERN.match(k) for k in experiment.train]
    if name == "scalability":
        columns = [(m, int(k["robots"])) for m in study.methods for k in kinds]
        tested = sorted({p.robots for p in experiment.test if p.robots} or {r["test_robots"]
                                                                           for r in mine})
        figures.heat_map(out / "scalability.png", mine, columns, tested)
        return "scalability.png"
    if name == "resilience":
        sizes = sorted({int(k["robots"]) for k in kinds})
        trained = sorted({study.conditions[k["condition"]].failures for k in kinds})
        tests = sorted({p.failures for p in experiment.test})
        figures.resilience_bars(out / "resilience.png", mine, list(study.methods), sizes, trained,
                                tests)
        return "resilience.png"
    return None


def _trajectories(out: Path, study: Study, found: list[Cell], name: str, experiment: Any,
                  rows: list[dict[str, Any]]) -> list[str]:
    """Per test point a figure: for each method, the best of its cells there (by test
    success), a few of its recorded successes and failures."""
    from tether.study.results import read_json

    lines = []
    for point in experiment.test:
        panels, chosen, radius, where = [], [], 2.0, ""
        for method in study.methods:
            candidates = [r for r in rows if r["method"] == method
                          and f"{r['train_robots']}r-{r['train_condition']}" in experiment.train
                          and r["point"] == _point_name(point, r["train_robots"])]
            if not candidates:
                panels.append((method.upper(), []))
                continue
            best = max(candidates, key=lambda r: r["success_rate"])
            cell = next(c for c in found if c.name == best["cell"])
            result = read_json(cell_dir(out, cell) / "tests" / f"{best['point']}.json") or {}
            log = out / result["log"] if result.get("log") else None
            shown = _shown_episodes(log, log.stat().st_mtime_ns) if log and log.is_file() else []
            panels.append((f"{method.upper()} ({cell.kind})", shown))
            radius = cell_config(out, cell).world.success_radius_m
            chosen.append(f"{method.upper()}: {cell.name} ({_rate(best)})")
            where = best["point"]
        if not chosen:
            continue
        file = f"{name}-{where}.png"
        figures.trajectory_panels(out / file, f"Cylinder paths at {where}", panels, radius)
        lines += [f"![trajectories at {file}]({file})", "",
                  f"Best model per method there: {'; '.join(chosen)}. Drawn from the first "
                  f"{experiment.record_episodes} test episodes, kept as message logs; "
                  "`tether replay render` draws any of them alone.", ""]
    return lines


@lru_cache(maxsize=64)
def _shown_episodes(log: Path, mtime_ns: int) -> list[Any]:
    """A few finished successes and failures of message log ``log``; decoded once per version
    of the file, as a running study redraws its report after every finished cell."""
    from tether.replay import conversations, episodes

    done = [e for e in episodes(conversations(log)) if e.finished]
    return ([e for e in done if e.success][:TRAJECTORY_SHOWN]
            + [e for e in done if not e.success][:TRAJECTORY_SHOWN])


def _point_name(point: Any, robots: int) -> str:
    from dataclasses import replace

    return replace(point, robots=point.robots or robots).name


def _cell_table(found: list[Cell], info: dict[str, Any]) -> list[str]:
    lines = ["## Cells", "",
             "| cell | status | training config | episodes | env ticks | training wall | "
             "selected (validation) | commit | config sha256 |",
             "|---|---|---|---|---|---|---|---|---|"]
    for cell in found:
        entry = info[cell.name]
        done = entry["training"] or {}
        origin = (done.get("provenance") or {})
        code = origin.get("code") or {}
        commit = (code.get("commit") or "?")[:10] + (" (dirty)" if code.get("dirty") else "")
        status = entry["status"]
        if entry["failure"]:
            status = f"failed: {entry['failure']['unit']}: {entry['failure']['error']}"
        selected = ""
        if done:
            v = done["validation"]
            selected = f"{done['selected_checkpoint']} ({v['successes']}/{v['episodes']})"
        lines.append(" | ".join([
            f"| {cell.name}", status, entry["training_label"],
            str(done.get("episodes", "")), f"{done['env_ticks']:,}" if done else "",
            f"{done['wall_s'] / 60:.1f} min" if done else "", selected,
            commit if done else "", (origin.get("config_sha256") or "")[:12]]) + " |")
    return lines + [""]


def _provenance(results: dict[str, Any]) -> list[str]:
    seen = []
    for entry in results["cells"].values():
        origin = (entry["training"] or {}).get("provenance")
        if origin:
            summary = {k: origin[k] for k in ("code", "versions", "machine")}
            if summary not in seen:
                seen.append(summary)
    driver = results["provenance"]
    lines = ["## Provenance", "",
             f"This report: commit {driver['code']['commit']}"
             + (" (uncommitted changes)" if driver["code"]["dirty"] else "")
             + f", on {driver['machine']['cpu']} ({driver['machine']['cores']} cores).", "",
             "The models were trained by:", ""]
    for origin in seen:
        versions = ", ".join(f"{k} {v}" for k, v in origin["versions"].items())
        machine = origin["machine"]
        gpu = f", GPU {machine['gpu']}" if machine.get("gpu") else ", no GPU"
        lines.append(f"- commit {origin['code']['commit']}"
                     + (" (uncommitted changes)" if origin["code"]["dirty"] else "")
                     + f"; {versions}; {machine['cpu']}, {machine['cores']} cores{gpu}")
    if not seen:
        lines.append("- no model trained yet")
    return lines + ["", "Each cell's run directory (cells/CELL/run) keeps its provenance.json, "
                    "config.yaml and episode records; each test point's file its own provenance."]
