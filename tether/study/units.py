"""The study's units of work, each run as its own process: `python -m tether.study.units`.

A unit is what a researcher would run by hand, and the engine only places units:

- ``train``: `tether run` of the cell (or `--resume` of the run it left), `tether select` on
  validation seeds, the chosen model's export (learner.export: what greedy acting needs) in
  ``models/CELL.pt``;
- ``test``: `tether eval` of that model at one test point on the fixed test seeds, and, where
  an experiment draws trajectories, the first episodes again with message logs (the same seeds,
  so the same episodes: the unit checks that they end the same way);
- ``record``: those message logs alone, for a point whose result was read back from a
  committed results.json without its episodes;
- ``holdout``: for a cell the study measures on its held-out stream (``holdout:``), the model
  at the point on that stream, beside the test: its own file, so it and the test run apart.

A unit's result is its file (tether.study.results), written last and atomically, so a unit
killed at any moment is simply run again.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from learner.atomic import StorageError
from learner.checkpoint import CheckpointError
from learner.config import ConfigError
from learner.provenance import provenance
from learner.records import read_events, read_records
from learner.run_dir import CONFIG_FILE, PROVENANCE_FILE, REPLAY_DIR, SUMMARY_FILE
from tether.evaluate import (
    BEST_FILE,
    checkpoint_overrides,
    evaluate_checkpoint,
    same_outcomes,
    select_best,
)
from tether.evaluate import record as record_log
from tether.launch import LaunchError, run_experiment
from tether.lifetime import unwind_on_sigterm
from tether.study.estimate import cell_config
from tether.study.results import (
    TESTS_DIR,
    TRAINED_FILE,
    cell_dir,
    holdout_file,
    model_path,
    outcomes,
    point_file,
    read_json,
    test_run_dir,
    tested,
    write_json,
)
from tether.study.spec import Cell, Study, TestPoint, cells
from tether.study.store import load_resolved

RUN_DIR = "run"


def train(out: Path, study: Study, cell: Cell) -> dict[str, Any]:
    """Train (or finish training) the cell, select its best checkpoint, keep the model."""
    run_dir = cell_dir(out, cell) / RUN_DIR
    if not (run_dir / SUMMARY_FILE).is_file():
        if (run_dir / CONFIG_FILE).is_file():
            run_experiment(None, {}, run_dir, resume=True)
        else:
            run_experiment(str(out / cell.training.config), cell.overrides, run_dir)
    selection = study.selection
    choice = select_best(run_dir, selection.episodes, selection.every, selection.last)
    from learner.export import export_model  # torch: a train unit's alone

    model = model_path(out, cell)
    model.parent.mkdir(parents=True, exist_ok=True)
    export_model(run_dir / BEST_FILE, model)  # the full checkpoint stays in the run directory
    records = read_records(run_dir)
    summary = {
        "episodes": len(records),
        "env_ticks": sum(r["ticks"] for r in records),
        "wall_s": training_wall_s(run_dir),
        "selected_checkpoint": choice["best"]["checkpoint"],
        "validation": {k: choice["best"][k] for k in ("episodes", "successes", "success_rate")},
        "provenance": read_json(run_dir / PROVENANCE_FILE),
    }
    write_json(cell_dir(out, cell) / TRAINED_FILE, summary)
    if not study.keep_replay:
        shutil.rmtree(run_dir / REPLAY_DIR, ignore_errors=True)
    return summary


def training_wall_s(run_dir: Path) -> float:
    """Wall-clock seconds of training up to the last checkpoint, summed over the run's starts
    (work after a start's last checkpoint was done again by the next start, so it does not
    count)."""
    total, started, last = 0.0, None, None
    for event in read_events(run_dir):
        if event["event"] == "started":
            total += (last - started) if started is not None and last is not None else 0.0
            started, last = event["time"], None
        elif event["event"] == "checkpoint" and started is not None:
            last = event["time"]
    return round(total + ((last - started) if started is not None and last is not None else 0.0), 1)


def test(out: Path, study: Study, cell: Cell, point: TestPoint, kept: int) -> dict[str, Any]:
    """Test the cell's model at ``point``; keep message logs of its first ``kept`` episodes."""
    count = study.test_episodes
    started = time.monotonic()
    run_dir = _fresh(test_run_dir(out, cell, point))
    summary = evaluate_checkpoint(model_path(out, cell), cell_config(out, cell).world,
                                  _test_episodes(point), count, "test", run_dir,
                                  **{"sims.envs": min(study.test_envs, count)})
    result = {key: summary[key] for key in ("episodes", "successes", "success_rate", "mean_ticks")}
    result["wall_s"] = round(time.monotonic() - started, 1)
    result["provenance"] = provenance()
    result["outcomes"] = outcomes(run_dir)  # which episodes failed (tether.study.breakdown)
    if kept:
        result["log"], log_dir = _record(out, study, cell, point, kept)
        result["log_matches_test"] = same_outcomes(log_dir, run_dir)
    write_json(point_file(out, cell, point), result)
    return result


def holdout(out: Path, study: Study, cell: Cell, point: TestPoint, kept: int) -> dict[str, Any]:
    """The cell's model at ``point`` on the validation stream of the study's held-out run seed."""
    if not cell.held_out(study):
        raise ConfigError(f"the study measures no held-out stream of {cell.name}")
    plan = study.holdout
    started = time.monotonic()
    run_dir = _fresh(holdout_file(out, cell, point).with_suffix(""))
    summary = evaluate_checkpoint(model_path(out, cell), cell_config(out, cell).world,
                                  _test_episodes(point), plan.episodes, "validation", run_dir,
                                  seed=plan.stream_seed,
                                  **{"sims.envs": min(study.test_envs, plan.episodes)})
    result = {"stream_seed": plan.stream_seed,
              **{key: summary[key] for key in ("episodes", "successes", "success_rate", "mean_ticks")},
              "wall_s": round(time.monotonic() - started, 1), "provenance": provenance(),
              "outcomes": outcomes(run_dir)}
    write_json(holdout_file(out, cell, point), result)
    return result


def record(out: Path, study: Study, cell: Cell, point: TestPoint, count: int) -> dict[str, Any]:
    """Keep message logs of the first ``count`` test episodes of a point tested elsewhere: a
    directory seeded from results.json holds the point's figures but not its episodes. The
    same seeds and a greedy policy give the same episodes; with the test's own episodes not
    here to compare, ``log_matches_test`` is None."""
    result = tested(out, cell, point)
    if result is None:
        raise ConfigError(f"{cell.name} is not tested at {point.name} yet: nothing to record")
    result["log"], _ = _record(out, study, cell, point, count)
    result["log_matches_test"] = None
    write_json(point_file(out, cell, point), result)
    return result


def _record(out: Path, study: Study, cell: Cell, point: TestPoint, count: int) -> tuple[str, Path]:
    """Message logs of the point's first ``count`` test episodes; their path in ``out`` and
    their run directory."""
    log_dir = _fresh(cell_dir(out, cell) / TESTS_DIR / f"{point.name}-log")
    overrides = checkpoint_overrides(model_path(out, cell), cell_config(out, cell).world,
                                     _test_episodes(point), study.test_episodes, "test",
                                     **{"sims.envs": min(study.test_envs, count)})
    log = record_log(overrides, None, log_dir, min(count, study.test_episodes))
    return str(log.relative_to(out)), log_dir


def _test_episodes(point: TestPoint) -> dict[str, Any]:
    """The test point as the ``episodes`` section of a run config."""
    return {"robots": point.robots, "scenario": point.scenario, "obstacles": point.obstacles,
            "gate_opening_m": point.gate_opening_m, "scenario_params": point.params,
            "failure_max_fraction": point.failures}


def _fresh(run_dir: Path) -> Path:
    """A test run is short: one a killed unit left half-done is started again from scratch."""
    if run_dir.exists():
        shutil.rmtree(run_dir)
    return run_dir


POINT_UNITS = {"test": test, "record": record, "holdout": holdout}
"""The kinds of unit done at one test point, and what does each."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tether.study.units", description=__doc__)
    parser.add_argument("out", type=Path, help="the study directory")
    parser.add_argument("unit", choices=["train", *POINT_UNITS])
    parser.add_argument("cell")
    parser.add_argument("point", nargs="?", help="test: the test point's name")
    args = parser.parse_args(argv)
    unwind_on_sigterm()  # the launcher stops its children
    study = load_resolved(args.out)
    cell = next((c for c in cells(study) if c.name == args.cell), None)
    if cell is None:
        parser.error(f"no cell {args.cell} in {args.out}")
    try:
        if args.unit == "train":
            train(args.out, study, cell)
            return 0
        for point, _, kept in cell.points:
            if point.name == args.point:
                POINT_UNITS[args.unit](args.out, study, cell, point, kept)
                return 0
    except (LaunchError, ConfigError, StorageError, CheckpointError, OSError) as err:
        print(f"tether study: {' '.join(sys.argv[2:] if argv is None else argv[1:])}: {err}",
              flush=True)  # the line the study reports for a failed unit
        return 1
    parser.error(f"cell {cell.name} has no test point {args.point}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
