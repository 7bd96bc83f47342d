"""What a study has found so far, read from its directory: one row per cell × test point.

Each piece of work leaves its own file, written atomically when it is done, so a study
killed at any moment keeps everything finished and nothing half-written:

- ``cells/CELL/trained.json``: the cell is trained and selected (``models/CELL.pt``);
- ``cells/CELL/tests/POINT.json``: the cell is tested at that point (``cells/CELL/tests/POINT/``
  holds that test's run directory, its episode records);
- ``cells/CELL/failed.json``: the cell's last failure, after its retries.

``results.json`` and ``results.csv`` are gathered from those files (``gather``); a study
re-run reads the same files, so nothing finished is done twice. ``results.json`` also pools each
test point over its training seeds (``points``: tether.study.statistics) and names every cell's
resolved training config (``run_config``), and what the units took against the estimate
(``cost``: tether.study.cost).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import time
from pathlib import Path
from typing import Any

from learner.algorithms import default_config
from learner.atomic import write_text_atomically
from learner.config import ExperimentConfig
from learner.provenance import provenance
from learner.records import read_records
from protocol.schema import to_dict
from tether.evaluate import SELECTION_FILE
from tether.study.holding import validations
from tether.study.spec import Cell, Study, TestPoint, kind_name
from tether.study.statistics import pooled, versus
from tether.study.store import paper_numbers

CELLS_DIR = "cells"
MODELS_DIR = "models"
TRAINED_FILE = "trained.json"
FAILED_FILE = "failed.json"
TESTS_DIR = "tests"
RESULTS_JSON = "results.json"
RESULTS_CSV = "results.csv"
HOLDOUT_KEY = "holdout"
"""A results row's held-out measurement (Study.holdout), where it has one."""
HOLDOUT_FIELDS = ("stream_seed", "episodes", "successes", "success_rate", "mean_ticks", "wall_s",
                  "provenance", "outcomes")
"""What a held-out measurement keeps (its file, less where it was restored from)."""
EVENTS_FILE = "events.jsonl"
"""When each unit started, finished, was retried or failed (tether.study.engine)."""
Z_95 = 1.959963984540054
"""Standard normal quantile of 0.975: the 95 % two-sided interval."""

CSV_COLUMNS = (
    "cell", "method", "seed", "train_robots", "train_condition", "train_scenario",
    "train_obstacles", "train_failures", "training", "point",
    "experiments", "test_robots", "scenario", "obstacles", "gate_opening_m", "failures",
    "episodes", "successes", "success_rate", "ci95_low", "ci95_high", "mean_ticks",
    "test_wall_s", "training_wall_s", "training_env_ticks", "training_episodes",
    "selected_checkpoint", "holdout_stream_seed", "holdout_episodes", "holdout_successes",
    "holdout_success_rate",
)


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion: sound at 0 % and 100 % too, where the
    normal approximation collapses to a point."""
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    denominator = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    # At 0 % the bounds meet p exactly only in exact arithmetic; rounding left 4e-19 above it.
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def cell_dir(out: Path, cell: Cell | str) -> Path:
    return out / CELLS_DIR / (cell if isinstance(cell, str) else cell.name)


def model_path(out: Path, cell: Cell | str) -> Path:
    return out / MODELS_DIR / f"{cell if isinstance(cell, str) else cell.name}.pt"


def point_file(out: Path, cell: Cell, point: TestPoint) -> Path:
    return cell_dir(out, cell) / TESTS_DIR / f"{point.name}.json"


def holdout_file(out: Path, cell: Cell, point: TestPoint) -> Path:
    return cell_dir(out, cell) / TESTS_DIR / f"{point.name}-{HOLDOUT_KEY}.json"


def test_run_dir(out: Path, cell: Cell, point: TestPoint) -> Path:
    return cell_dir(out, cell) / TESTS_DIR / point.name


def outcomes(run_dir: Path) -> str | None:
    """Each test episode's outcome, '1' a success and '0' not, in test-stream order (episode 0
    first), from a test run's records; None where the run directory holds none."""
    if not (run_dir / "episodes.jsonl").is_file():
        return None
    success = {r["episode"]: r["success"] for r in read_records(run_dir)}
    return "".join("1" if success[index] else "0" for index in range(len(success)))


def read_json(path: Path) -> dict[str, Any] | None:
    """A finished piece's file, or None while it is not there."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomically(path, json.dumps(data, indent=2) + "\n")


def read_events(out: Path) -> list[dict[str, Any]]:
    """The study's events, less any line that does not parse: units on several nodes append
    to the file, which a shared file system need not keep whole (docs/study.md)."""
    path = out / EVENTS_FILE
    events = []
    for line in path.read_text().splitlines() if path.exists() else []:
        with contextlib.suppress(json.JSONDecodeError):
            events.append(json.loads(line))
    return events


def write_event(out: Path, event: str, **details: Any) -> None:
    """One line in the study's events.jsonl (a single short append: whole lines)."""
    line = json.dumps({"time": round(time.time(), 3), "event": event} | details) + "\n"
    with open(out / EVENTS_FILE, "a", encoding="utf-8") as events:
        events.write(line)


def trained(out: Path, cell: Cell) -> dict[str, Any] | None:
    """The cell's training summary once it is trained, selected and its model in place."""
    summary = read_json(cell_dir(out, cell) / TRAINED_FILE)
    return summary if summary is not None and model_path(out, cell).is_file() else None


def tested(out: Path, cell: Cell, point: TestPoint) -> dict[str, Any] | None:
    return read_json(point_file(out, cell, point))


def failure(out: Path, cell: Cell) -> dict[str, Any] | None:
    return read_json(cell_dir(out, cell) / FAILED_FILE)


def gather(out: Path, study: Study, found: list[Cell]) -> dict[str, Any]:
    """Everything the study directory holds, as results.json lays it out."""
    cells, rows = {}, []
    for cell in found:
        training = _with_run_facts(out, cell, trained(out, cell))
        failed = failure(out, cell)
        status = "failed" if failed else "trained" if training else "not run yet"
        cells[cell.name] = {"method": cell.method, "seed": cell.seed, "kind": cell.kind,
                            "training_config": cell.training.config,
                            "training_label": training_label(cell), "status": status,
                            "run_config": run_config(out, cell),
                            "training": training, "failure": failed}
        for point, experiments, _ in cell.points:
            result = tested(out, cell, point)
            if result is not None:
                if result.get("outcomes") is None:  # a point tested before its file kept them
                    result["outcomes"] = outcomes(test_run_dir(out, cell, point))
                rows.append(_row(cell, point, experiments, training, result,
                                 held_out(out, study, cell, point)))
    from tether.study.cost import cost  # cost reads this module's unit files

    origin = provenance()
    return {"study": study.name, "provenance": origin, "cells": cells, "rows": rows,
            "points": pool_points(rows, published(paper_numbers(out, study))),
            "cost": cost(out, study, found, origin["machine"]["cores"])}


def run_config(out: Path, cell: Cell) -> dict[str, Any]:
    """The config the cell trains with, resolved: its file and overrides, the algorithm's
    settings with their defaults, learning rates as numbers."""
    from tether.study.estimate import cell_config  # estimate reads this module's events

    return run_settings(cell_config(out, cell))


def run_settings(config: ExperimentConfig) -> dict[str, Any]:
    """A resolved config as `run_config` gives it: two configs that train alike compare equal."""
    algorithm = default_config(config.policy, config.algorithm)
    settings = to_dict(algorithm)
    if hasattr(algorithm, "actor_critic_rates"):
        settings["learning_rates"] = list(algorithm.actor_critic_rates)
    return to_dict(config) | {"algorithm": settings}


def _with_run_facts(out: Path, cell: Cell,
                    training: dict[str, Any] | None) -> dict[str, Any] | None:
    """The training summary with how many training episodes succeeded, the training curve
    (tether.study.curves) and what selection's validations found (tether.study.holding), read
    from the run directory once (then results.json keeps them, for a directory seeded without
    run dirs)."""
    if training is None:
        return training
    from tether.study.curves import CURVE_KEY, curve  # the curves read this module's files

    run_dir = cell_dir(out, cell) / "run"
    facts = {}
    wanted = {"successful_episodes", CURVE_KEY} - training.keys()
    if wanted and (run_dir / "episodes.jsonl").is_file():
        records = read_records(run_dir)
        facts["successful_episodes"] = sum(bool(r["success"]) for r in records)
        facts[CURVE_KEY] = curve(records)
    selection = None if "validations" in training else read_json(run_dir / SELECTION_FILE)
    if selection is not None:
        facts["validations"] = validations(selection["tried"])
    return training | facts


def published(paper: dict[str, Any]) -> dict[tuple[str, str, str], float]:
    """The paper's success rates in % by (method, training kind, test point)."""
    return {(p["method"], p["train"], p["test"]): p["value"] for p in paper.get("success_pct", [])}


def pool_points(rows: list[dict[str, Any]],
                paper: dict[tuple[str, str, str], float]) -> list[dict[str, Any]]:
    """One entry per model (method and training kind) and test point: each seed's rate, the
    pooled rate and its interval over seeds and episodes, and the paper's number beside it."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["method"], row_kind(row), row["point"]), []).append(row)
    points = []
    for (method, kind, point), mine in groups.items():
        mine = sorted(mine, key=lambda r: r["seed"])
        pool = pooled(tuple((r["successes"], r["episodes"]) for r in mine))
        value = paper.get((method, kind, point))
        rates = [r["success_rate"] for r in mine]
        points.append({
            **{key: mine[0][key] for key in POINT_KEYS}, "kind": kind,
            "seeds": [{key: r[key] for key in SEED_KEYS} for r in mine],
            "success_rate": pool.rate, "ci95_low": pool.low, "ci95_high": pool.high,
            "seed_spread": max(rates) - min(rates),
            "paper": value, "minus_paper": None if value is None else pool.rate * 100 - value,
            "vs_paper": None if value is None else versus(pool.low * 100, pool.high * 100, value),
        })
    return points


POINT_KEYS = ("method", "train_robots", "train_condition", "train_failures", "training", "point",
              "experiments", "test_robots", "scenario", "obstacles", "gate_opening_m", "failures")
"""What a pooled point shares with each of its rows."""
SEED_KEYS = ("seed", "cell", "successes", "episodes", "success_rate", "ci95_low", "ci95_high")
"""What a pooled point keeps of each seed's row."""


def row_kind(row: dict[str, Any]) -> str:
    """The training kind of a results row's cell (``4r-open``)."""
    return kind_name(row["train_robots"], row["train_condition"])


def training_label(cell: Cell) -> str:
    """The recipe's name, and the method's overlay for the cell's condition and kind where it
    has one (``dqn-fast + algorithm.progress_reward_per_m=20``), so no table passes a cell
    trained with an overlay off as trained with the recipe alone."""
    label = cell.training.label or Path(cell.training.config).stem
    overlay = cell.training.overlay(cell.robots, cell.condition)
    return " + ".join([label, *(f"{key}={value}" for key, value in overlay.items())])


def _row(cell: Cell, point: TestPoint, experiments: tuple[str, ...],
         training: dict[str, Any] | None, result: dict[str, Any],
         held: dict[str, Any] | None) -> dict[str, Any]:
    low, high = wilson_interval(result["successes"], result["episodes"])
    training = training or {}
    return {
        "cell": cell.name, "method": cell.method, "seed": cell.seed,
        "train_robots": cell.robots, "train_condition": cell.condition,
        "train_scenario": cell.settings.scenario, "train_obstacles": cell.settings.obstacles,
        "train_failures": cell.settings.failures,
        "training": training_label(cell), "point": point.name,
        "experiments": list(experiments), "test_robots": point.robots,
        "scenario": point.scenario, "obstacles": point.obstacles,
        "gate_opening_m": point.gate_opening_m, "failures": point.failures,
        "episodes": result["episodes"], "successes": result["successes"],
        "success_rate": result["success_rate"], "ci95_low": low, "ci95_high": high,
        "mean_ticks": result["mean_ticks"], "test_wall_s": result["wall_s"],
        "training_wall_s": training.get("wall_s"), "training_env_ticks": training.get("env_ticks"),
        "training_episodes": training.get("episodes"),
        "selected_checkpoint": training.get("selected_checkpoint"),
        "test_provenance": result.get("provenance"), "outcomes": result["outcomes"],
        HOLDOUT_KEY: held,
    }


def held_out(out: Path, study: Study, cell: Cell, point: TestPoint) -> dict[str, Any] | None:
    """The cell's held-out measurement at ``point`` as the study asks for it now, or None while
    there is none (one of another stream or length counts as none)."""
    plan, mine = study.holdout, read_json(holdout_file(out, cell, point))
    if plan is None or mine is None:
        return None
    if (mine["stream_seed"], mine["episodes"]) != (plan.stream_seed, plan.episodes):
        return None
    return {key: mine.get(key) for key in HOLDOUT_FIELDS}


def point_done(out: Path, study: Study, cell: Cell, point: TestPoint) -> bool:
    """Whether the cell is tested at ``point`` and, where the study asks it, held out there."""
    return tested(out, cell, point) is not None and (
        not cell.held_out(study) or held_out(out, study, cell, point) is not None)


def restore(out: Path, study: Study, found: list[Cell]) -> int:
    """Write back the unit files that ``out/results.json`` records but ``out`` lacks — a study
    directory seeded with a committed results.json and its models continues from them. Returns
    how many files it wrote. A cell counts as trained only with its model in ``models/``."""
    results = read_json(out / RESULTS_JSON)
    if results is None:
        return 0
    written = 0
    by_name = {cell.name: cell for cell in found}
    for name, entry in results.get("cells", {}).items():
        cell = by_name.get(name)
        if cell is None or not entry.get("training") or not model_path(out, cell).is_file():
            continue
        if trained(out, cell) is None:
            write_json(cell_dir(out, cell) / TRAINED_FILE, entry["training"])
            written += 1
        for row in (r for r in results.get("rows", []) if r["cell"] == name):
            point = next((p for p, _, _ in cell.points if p.name == row["point"]), None)
            if point is not None and tested(out, cell, point) is None:
                write_json(point_file(out, cell, point), {
                    "episodes": row["episodes"], "successes": row["successes"],
                    "success_rate": row["success_rate"], "mean_ticks": row["mean_ticks"],
                    "wall_s": row["test_wall_s"], "provenance": row.get("test_provenance"),
                    "outcomes": row.get("outcomes"), "restored_from": RESULTS_JSON})
                written += 1
            held = row.get(HOLDOUT_KEY)
            if point is not None and held and read_json(holdout_file(out, cell, point)) is None:
                write_json(holdout_file(out, cell, point), held | {"restored_from": RESULTS_JSON})
                written += 1
    return written


def forget(out: Path, study: Study, names: set[str]) -> None:
    """Drop cells from ``out/results.json``, pooled points recomputed without them, so that
    `restore` cannot write their rows back once a new model of the same name is in place."""
    results = read_json(out / RESULTS_JSON)
    if results is None:
        return
    rows = [row for row in results["rows"] if row["cell"] not in names]
    write_results(out, results | {
        "cells": {name: entry for name, entry in results["cells"].items() if name not in names},
        "rows": rows, "points": pool_points(rows, published(paper_numbers(out, study)))})


def write_results(out: Path, results: dict[str, Any]) -> None:
    write_text_atomically(out / RESULTS_JSON, json.dumps(results, indent=2) + "\n")
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=CSV_COLUMNS, extrasaction="ignore",
                            lineterminator="\n")
    writer.writeheader()
    for row in results["rows"]:
        held = {f"{HOLDOUT_KEY}_{key}": value for key, value in (row.get(HOLDOUT_KEY) or {}).items()}
        writer.writerow(row | held | {"experiments": ";".join(row["experiments"])})
    write_text_atomically(out / RESULTS_CSV, text.getvalue())
