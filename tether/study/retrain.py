"""`tether study --retrain PATTERN`: train some cells again with a new recipe, in the same
study directory, and keep every other finished cell.

A directory keeps one study (tether.study.store). With ``--retrain`` the study file may differ
from the directory's copy only in what cells train with (``training``, ``set``, the settings of
the conditions), every cell whose resolved config or training label changes must match a
pattern, and the matching cells are *retired* before the new copy is written: their directory,
model and results.json entry move under ``retired/CELL-TIME/``, laid out as a study directory
holding that one cell, so the old results stay as evidence.

Cells are retired only while the directory's copy differs from the new study. The copy is
replaced after the last cell is retired, so once it equals the new study every cell in the
directory trained under it, and the same command again (after a kill, or to continue) retires
nothing more.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from learner.config import config_from_data, parse_yaml
from tether.study.results import (
    RESULTS_JSON,
    cell_dir,
    forget,
    model_path,
    read_json,
    run_settings,
    training_label,
    write_event,
    write_json,
)
from tether.study.spec import Cell, Study, StudyError, cells, matching
from tether.study.store import (
    STUDY_FILE,
    another_study,
    differing,
    kept_files,
    load_resolved,
    study_files,
    study_of,
    write_study,
)

RETIRED_DIR = "retired"
NAMED = 5
"""Cells an error names before it says how many more there are."""


def prepare_retraining(out: Path, study_path: Path, patterns: list[str]) -> Study:
    """`tether.study.store.prepare` for ``--retrain``: retire the cells ``patterns`` match, then
    write the new copy of the study into ``out``."""
    files = study_files(study_path)
    chosen = to_retire(out, files, patterns, str(study_path))
    if chosen:
        results = read_json(out / RESULTS_JSON)
        retired = [cell.name for cell in chosen if retire(out, cell, results)]
        forget(out, load_resolved(out), {cell.name for cell in chosen})
        print(f"study: retired {len(retired)} cells to {out / RETIRED_DIR}: {named(retired)}",
              flush=True)
    return write_study(out, files, study_path)


def retire_lines(out: Path, study_path: Path, patterns: list[str]) -> list[str]:
    """`--dry-run`'s account of what ``--retrain`` would retire; it retires nothing."""
    chosen = to_retire(out, study_files(study_path), patterns, str(study_path))
    if not chosen:
        return [f"--retrain: retires nothing ({out} holds no other version of this study)"]
    held = [cell.name for cell in chosen if _held(out, cell)]
    empty = len(chosen) - len(held)
    return [f"--retrain: would retire {len(held)} cells to {out / RETIRED_DIR}"
            f"{f' ({empty} more it names hold nothing yet)' if empty else ''}: {named(held)}"]


def to_retire(out: Path, files: dict[str, str], patterns: list[str], source: str) -> list[Cell]:
    """The cells ``patterns`` name, to retire before ``out`` takes the study ``files``: none
    once ``out``'s copy equals them. Refuses a study that differs in more than what its cells
    train with, and a changed cell no pattern matches."""
    new = study_of(files, source)
    found = cells(new)
    for pattern in patterns:
        matching(found, [pattern], "--retrain")
    if not (out / STUDY_FILE).is_file() or not differing(out, files):
        return []
    held = kept_files(out)
    old = study_of(held, str(out / STUDY_FILE))
    apart = [f.name for f in fields(Study)
             if getattr(_beyond_training(old), f.name) != getattr(_beyond_training(new), f.name)]
    if apart:
        raise another_study(out, STUDY_FILE, "continue it with its own study file, or choose "
                            "another --out", f" in {', '.join(apart)}, not only in what cells train with")
    chosen = matching(found, patterns, "--retrain")
    before, after = _trains_with(held, old), _trains_with(files, new)
    names = {cell.name for cell in chosen}
    uncovered = [name for name, now in after.items() if before.get(name) != now and name not in names]
    if uncovered:
        raise StudyError(f"{len(uncovered)} cells train differently under {source} and match no "
                         f"--retrain pattern: {named(uncovered)}")
    return chosen


def retire(out: Path, cell: Cell, results: dict[str, Any] | None) -> Path | None:
    """Move what ``out`` holds of ``cell`` (its directory, its model, its entry and rows of
    ``results``) under ``retired/CELL-TIME/``; the folder, or None where it holds nothing."""
    held = _held(out, cell)
    if not held:
        return None
    to = out / RETIRED_DIR / f"{cell.name}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}"
    if results is not None:
        write_json(to / RESULTS_JSON, {"cell": results["cells"].get(cell.name),
                                       "rows": [r for r in results["rows"] if r["cell"] == cell.name]})
    for where in held:
        where(to, cell).parent.mkdir(parents=True, exist_ok=True)
        where(out, cell).rename(where(to, cell))
    write_event(out, "retired", cell=cell.name, to=str(to.relative_to(out)))
    return to


def named(names: list[str]) -> str:
    """The first few ``names``, and how many more."""
    more = f" and {len(names) - NAMED} more" if len(names) > NAMED else ""
    return ", ".join(names[:NAMED]) + more


def _held(out: Path, cell: Cell) -> list[Callable[[Path, Cell], Path]]:
    """Where ``out`` holds something of ``cell``, as the functions that place it in a study
    directory (a retired folder too); the model first: without it the cell is not trained."""
    return [where for where in (model_path, cell_dir) if where(out, cell).exists()]


def _beyond_training(study: Study) -> Study:
    """The study less what only feeds its cells' run configs; the conditions kept by name."""
    return replace(study, training={}, set={}, conditions=dict.fromkeys(study.conditions))


def _trains_with(files: dict[str, str], study: Study) -> dict[str, tuple[dict[str, Any], str]]:
    """Per cell: its resolved run config (as results.json's ``run_config``) and training label."""
    configs = {name: parse_yaml(files[name]) for name in {plan.config for plan in study.training.values()}}
    return {cell.name: (run_settings(config_from_data(configs[cell.training.config], cell.overrides,
                                                      cell.training.config)), training_label(cell))
            for cell in cells(study)}
