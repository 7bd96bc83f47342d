"""report.md: how this study differs from the paper, its caveats, our verdict on each of the
paper's findings, every experiment's figure and table with the paper's number beside ours and,
where it tests failures or a gate, which test episodes fail (tether.study.breakdown), the
training curves, and where each model came from. It is drawn from results alone
(`tether study --report DIR`).

Every point gives each seed's rate with its 95 % Wilson interval over the test episodes, and
the rate pooled over the seeds with a 95 % interval over seeds and episodes
(tether.study.statistics); every row names the training config its model came from, so no
figure of a faster variant passes for the paper's.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from learner.atomic import write_text_atomically
from tether.study import (
    breakdown,
    caveats,
    cost,
    curves,
    figures,
    findings,
    heldout,
    holding,
    paper_diff,
)
from tether.study.estimate import cell_config
from tether.study.results import cell_dir, read_json, row_kind
from tether.study.spec import KIND_PATTERN, Cell, Study, cells
from tether.study.store import paper_numbers
from tether.study.words import kind_words, percent, point_words

REPORT_FILE = "report.md"
PROVENANCE_FILE = "provenance.md"
"""The commits, versions and machines behind the report: a provenance table, kept out of the
report's prose."""
TRAJECTORY_SHOWN = 2
"""Successes and failures drawn per method in a trajectory figure."""


def write_report(out: Path, study: Study, results: dict[str, Any]) -> None:
    paper = paper_numbers(out, study)
    found = cells(study)
    seeds = len(study.seeds)
    lines = [f"# Study `{study.name}`", "",
             f"Drawn by `tether study` on {time.strftime('%Y-%m-%d %H:%M %Z')} from the results "
             f"in this directory. {_progress(found, results)}", "",
             f"Ours are greedy test runs on the fixed test seeds ({study.test_episodes} episodes "
             f"per point) of models trained on {seeds} seed{'s' if seeds > 1 else ''} "
             f"({', '.join(map(str, study.seeds))}). Each seed's rate has its 95 % Wilson "
             "interval over its test episodes; the pooled rate is the mean of the seeds' rates, "
             "its 95 % interval a two-level bootstrap over the seeds and, within each, the "
             "episodes (docs/study.md, The report). Each row names the training config its "
             "model came from."
             + (f" The paper's numbers are from {paper['source']}." if paper.get("source") else ""),
             ""]
    lines += _differences(study, results, paper)
    noted = caveats.caveats(results)
    lines += ["## Caveats", "", *([f"- {line}" for line in noted] or ["None found."]), ""]
    if paper.get("findings"):
        lines += ["## The paper's findings, and our verdict", "",
                  *findings.table(findings.verdicts(paper["findings"], results["points"])), "",
                  f"Thresholds (ours): robust means within {findings.ROBUST_POINTS:g} points, a "
                  f"slight drop at most {findings.SLIGHT_DROP_POINTS:g}.", ""]
    broken_down: set[tuple[str, str, str]] = set()
    for name, experiment in study.experiments.items():
        lines += [f"## {name.replace('_', ' ').capitalize()}", ""]
        figure = _figure(out, study, name, experiment, results["points"])
        if figure:
            lines += [f"![{name}]({figure})", ""]
        lines += _table(study, found, name, experiment, results, paper)
        lines += _breakdown(out, study, found, name, experiment, results["rows"], broken_down)
        if experiment.record_episodes:
            lines += ["", *_trajectories(out, study, found, name, experiment, results["rows"])]
        lines.append("")
    lines += heldout.table(study, found, results["rows"])
    lines += ["## Training curves", "", *curves.training_curves(out, study, found, results["cells"])]
    lines += cost.table(results["cost"])
    lines += _cell_table(found, results["cells"])
    lines += ["## Provenance", "", f"Where this report and each model came from: "
              f"[{PROVENANCE_FILE}]({PROVENANCE_FILE})."]
    write_text_atomically(out / PROVENANCE_FILE, "\n".join(_provenance(study, results)) + "\n")
    write_text_atomically(out / REPORT_FILE, "\n".join(lines) + "\n")


def _differences(study: Study, results: dict[str, Any], paper: dict[str, Any]) -> list[str]:
    if not paper.get("setting"):
        return []
    return ["## How this study differs from the paper", "",
            "Drawn from the configs our cells trained with (results.json `run_config`) and the "
            "paper's setting as its text gives it (the paper file's `setting`).", "",
            *paper_diff.table(paper_diff.differences(study, results, paper["setting"])), ""]


def _progress(found: list[Cell], results: dict[str, Any]) -> str:
    statuses = [results["cells"][c.name]["status"] for c in found]
    points = sum(len(c.points) for c in found)
    return (f"{statuses.count('trained')} of {len(found)} cells trained, "
            f"{statuses.count('failed')} failed; {len(results['rows'])} of {points} test points "
            f"done.")


def _rate(row: dict[str, Any] | None) -> str:
    return "not run yet" if row is None else percent(row["success_rate"], row["ci95_low"], row["ci95_high"])


def _table(study: Study, found: list[Cell], name: str, experiment: Any,
           results: dict[str, Any], paper: dict[str, Any]) -> list[str]:
    """A row per model and test point: each seed, the pooled rate and the paper's number."""
    rows = {(r["cell"], r["point"]): r for r in results["rows"]}
    pooled = {(p["method"], p["kind"], p["point"]): p for p in results["points"]}
    with_paper = any(p["experiment"] == name for p in paper.get("success_pct", []))
    header = ["model", "training", "test", *(f"seed {s}" for s in study.seeds), "pooled [95 %]"]
    if with_paper:
        header += ["paper", "ours − paper", "vs paper"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for method, kind, mine in _models(found, experiment):
        label = results["cells"][mine[0].name]["training_label"]
        for point, asked, _ in mine[0].points:
            if name not in asked:
                continue
            out = [_model_words(study, method, kind), label, point_words(point)]
            for cell in mine:
                row = rows.get((cell.name, point.name))
                failed = row is None and results["cells"][cell.name]["status"] == "failed"
                out.append("failed" if failed else _rate(row))
            pool = pooled.get((method, kind, point.name))
            out.append("not run yet" if pool is None else
                       percent(pool["success_rate"], pool["ci95_low"], pool["ci95_high"]))
            if with_paper:
                value = pool["paper"] if pool else None
                out += (["—", "—", "—"] if value is None or pool is None else
                        [f"{value:.1f} %", f"{pool['minus_paper']:+.1f}", pool["vs_paper"]])
            lines.append("| " + " | ".join(out) + " |")
    return lines


def _models(found: list[Cell], experiment: Any) -> list[tuple[str, str, list[Cell]]]:
    """Each model the experiment trains (method and training kind) with its cells, a seed each."""
    models = dict.fromkeys((c.method, c.kind) for c in found if c.kind in experiment.train)
    return [(method, kind, [c for c in found if (c.method, c.kind) == (method, kind)])
            for method, kind in models]


def _model_words(study: Study, method: str, kind: str) -> str:
    return f"{method.upper()}, {kind_words(study, kind)}"


def _breakdown(out: Path, study: Study, found: list[Cell], name: str, experiment: Any,
               rows: list[dict[str, Any]], shown: set[tuple[str, str, str]]) -> list[str]:
    """Under an experiment with failures or a gate: which test episodes each model fails, its
    episodes grouped by their layouts (tether.study.breakdown); once per model and tested point,
    under the first experiment that tests it (``shown``)."""
    outcomes = {(r["cell"], r["point"]): r.get("outcomes") for r in rows}
    lines, notes = [], {}
    for method, kind, mine in _models(found, experiment):
        for point, asked, _ in mine[0].points:
            if (name not in asked or breakdown.grouped_by(point) is None
                    or (method, kind, point.name) in shown):
                continue
            tested = [(c, outcomes[(c.name, point.name)]) for c in mine
                      if (c.name, point.name) in outcomes]
            if not tested:
                continue
            shown.add((method, kind, point.name))
            notes[breakdown.grouped_by(point)] = None
            counts = breakdown.pooled([(point, cell_config(out, c).world, kept)
                                       for c, kept in tested if kept])
            lines.append((_model_words(study, method, kind), point_words(point),
                          [(c.seed, bool(kept)) for c, kept in tested], counts))
    if not lines:
        return []
    return ["", "### Which test episodes fail", "",
            f"Each model's test episodes grouped by their layout ({'; '.join(notes)}), as "
            "successes / episodes summed over the seeds listed; a seed tested before the study "
            "kept each episode's outcome is listed as having none.", "",
            *breakdown.table(lines)]


def _figure(out: Path, study: Study, name: str, experiment: Any,
            points: list[dict[str, Any]]) -> str | None:
    """The heat map for scalability, the bars for resilience, from the pooled points; None for
    the others."""
    mine = [p for p in points if name in p["experiments"]]
    kinds = [KIND_PATTERN.match(k) for k in experiment.train]
    if name == "scalability":
        columns = [(m, int(k["robots"])) for m in study.methods for k in kinds]
        tested = sorted({p.robots for p in experiment.test if p.robots} or {r["test_robots"]
                                                                           for r in mine})
        figures.heat_map(out / "scalability.png", mine, columns, tested, len(study.seeds))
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
    lines = []
    for point in experiment.test:
        panels, chosen, radius, where = [], [], 2.0, point
        for method in study.methods:
            candidates = [r for r in rows if r["method"] == method
                          and row_kind(r) in experiment.train
                          and r["point"] == _with_robots(point, r["train_robots"]).name]
            if not candidates:
                panels.append((method.upper(), []))
                continue
            best = max(candidates, key=lambda r: r["success_rate"])
            cell = next(c for c in found if c.name == best["cell"])
            result = read_json(cell_dir(out, cell) / "tests" / f"{best['point']}.json") or {}
            log = out / result["log"] if result.get("log") else None
            shown = _shown_episodes(log, log.stat().st_mtime_ns) if log and log.is_file() else []
            panels.append((f"{method.upper()} (trained with {kind_words(study, cell.kind)}, "
                           f"seed {cell.seed})", shown))
            radius = cell_config(out, cell).world.success_radius_m
            chosen.append(f"{method.upper()}: {cell.name} ({_rate(best)})")
            where = _with_robots(point, best["train_robots"])
        if not chosen:
            continue
        file = f"{name}-{where.name}.png"
        figures.trajectory_panels(out / file, f"Paths tested with {point_words(where)}: each "
                                  "method's best model, successes then failures", panels, radius)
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


def _with_robots(point: Any, robots: int) -> Any:
    """The point with its team size, where it takes the cell's."""
    return replace(point, robots=point.robots or robots)


def _cell_table(found: list[Cell], info: dict[str, Any]) -> list[str]:
    lines = ["## Cells", "",
             f"The last column: the first checkpoint selection validated at "
             f"{holding.TARGET * 100:g} % or more, and how many of the later ones it validated "
             "stayed there (docs/study.md, The report).", "",
             "| cell | status | training config | episodes | env ticks | training wall | "
             f"selected (validation) | held at {holding.TARGET * 100:g} % |",
             "|---|---|---|---|---|---|---|---|"]
    for cell in found:
        entry = info[cell.name]
        done = entry["training"] or {}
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
            holding.words(holding.held(done))]) + " |")
    return lines + [""]


def _provenance(study: Study, results: dict[str, Any]) -> list[str]:
    """Where the report and each model came from, as a table: one row per code, versions and
    machine that trained any, naming its cells, so a commit is written once however many cells
    it trained."""
    trained_by: dict[str, tuple[dict[str, Any], list[str]]] = {}
    for name, entry in results["cells"].items():
        origin = (entry["training"] or {}).get("provenance")
        if origin:
            summary = {k: origin[k] for k in ("code", "versions", "machine")}
            trained_by.setdefault(json.dumps(summary, sort_keys=True), (summary, []))[1].append(name)
    lines = [f"# Provenance of study `{study.name}`", "", "| what | commit | versions | machine |",
             "|---|---|---|---|",
             _provenance_row("this report", results["provenance"])]
    lines += [_provenance_row("trained " + ", ".join(names), origin)
              for origin, names in trained_by.values()]
    if not trained_by:
        lines.append("| no model trained yet | | | |")
    return lines + ["", "results.json keeps each cell's resolved run config and the sha256 of "
                    "the config it trained with (`cells.CELL.training.provenance`); each cell's "
                    "run directory (cells/CELL/run) its provenance.json, config.yaml and episode "
                    "records; each test point's file its own provenance."]


def _provenance_row(what: str, origin: dict[str, Any]) -> str:
    code, machine = origin["code"], origin["machine"]
    commit = code["commit"] + (" (uncommitted changes)" if code["dirty"] else "")
    versions = ", ".join(f"{k} {v}" for k, v in origin.get("versions", {}).items())
    gpu = f"GPU {machine['gpu']}" if machine.get("gpu") else "no GPU"
    return f"| {what} | {commit} | {versions} | {machine['cpu']}, {machine['cores']} cores, {gpu} |"
