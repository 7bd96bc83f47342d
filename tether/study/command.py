"""What `tether study` does with its arguments: run (--retrain some cells first), list
(--dry-run) or redraw (--report)."""

from __future__ import annotations

import os
from pathlib import Path

from tether.study.spec import StudyError, cells, check_cell_configs, load_study, matching


def study_command(study_path: Path | None, out: Path | None, *, only: list[str] | None,
                  dry_run: bool, address: str | None, report: Path | None,
                  retrain: list[str] | None) -> int:
    if report is not None:
        if study_path or out or dry_run or only or retrain:
            raise StudyError("--report DIR redraws a study directory alone: drop the other "
                             "arguments")
        return redraw(report)
    if study_path is None:
        raise StudyError("tether study needs a study file (e.g. configs/studies/paper.yaml)")
    if retrain and out is None:
        raise StudyError("--retrain retires cells of a study directory: give it --out DIR")
    if dry_run:
        if retrain:
            from tether.study.retrain import retire_lines

            print("\n".join(retire_lines(out, study_path, retrain)))
        study, _ = load_study(study_path)
        found = matching(cells(study), only)
        check_cell_configs(Path.cwd(), found)
        from tether.study.estimate import measured_scale, plan_lines

        scale = measured_scale(out, Path.cwd(), study, found) if out else None
        print("\n".join(plan_lines(Path.cwd(), study, found, scale, os.cpu_count() or 1)))
        return 0
    if out is None:
        raise StudyError("tether study needs --out DIR, the study directory")
    from tether.study.engine import run_study

    return run_study(study_path, out, only, address, retrain)


def redraw(out: Path) -> int:
    from tether.study.report import write_report
    from tether.study.results import gather, write_results
    from tether.study.store import load_resolved

    study = load_resolved(out)
    results = gather(out, study, cells(study))
    write_results(out, results)
    write_report(out, study, results)
    print(f"tether study: redrew {out}/report.md from {len(results['rows'])} results")
    return 0
