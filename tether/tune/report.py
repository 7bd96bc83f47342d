"""A search's summary in its directory (``report.md``): the trials by state, the best trials with
their params and per-run outcomes, and the parameter importances, all read from the storage."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from learner.atomic import write_text_atomically

REPORT_FILE = "report.md"
BEST_SHOWN = 5


def write_report(out: Path, study: optuna.Study, measure: str) -> Path:
    """Write ``out/report.md`` for ``study`` (whose values count ``measure``); returns its path."""
    trials = study.get_trials(deepcopy=False)
    counts = {state.name.lower(): sum(t.state == state for t in trials) for state in TrialState}
    complete = sorted((t for t in trials if t.state == TrialState.COMPLETE), key=lambda t: t.value)
    lines = [f"# Search `{study.study_name}`", "",
             ", ".join(f"{n} {state}" for state, n in counts.items() if n) or "no trials yet", "",
             f"Value: {measure.replace('_', ' ')} to the validation target, summed over the runs "
             "(a missed target counts the budget plus its penalty; less is better).", ""]
    if complete:
        lines += ["## Best trials", "", *_best_table(complete[:BEST_SHOWN]), "",
                  f"### Trial {complete[0].number}, run by run", "", *_runs_table(complete[0]), ""]
    lines += ["## Parameter importances", "", *_importances(study), ""]
    path = out / REPORT_FILE
    write_text_atomically(path, "\n".join(lines))
    return path


def _best_table(best: list[FrozenTrial]) -> list[str]:
    keys = sorted({key for t in best for key in t.params})
    rows = ["| trial | value | episodes | wall s | " + " | ".join(f"`{k}`" for k in keys) + " |",
            "|---:|---:|---:|---:|" + "---|" * len(keys)]
    for t in best:
        rows.append(f"| {t.number} | {t.value:,.0f} | {t.user_attrs.get('episodes', '')} | "
                    f"{t.user_attrs.get('wall_s', '')} | "
                    + " | ".join(_shown(t.params.get(k)) for k in keys) + " |")
    return rows


def _runs_table(trial: FrozenTrial) -> list[str]:
    rows = ["| run | reached | episodes | ticks | best validation | value | wall s |",
            "|---|---|---:|---:|---:|---:|---:|"]
    for name, run in trial.user_attrs.get("runs", {}).items():
        best = run["best_validation"]
        rows.append(f"| {name} | {'yes' if run['reached'] else 'no'} | {run['episodes']} | "
                    f"{run['ticks']:,} | {'-' if best is None else f'{best:.0%}'} | "
                    f"{run['value']:,.0f} | {run['wall_s']} |")
    return rows


def _importances(study: optuna.Study) -> list[str]:
    """Optuna's default evaluator over the complete trials; too few give none."""
    try:
        found = optuna.importance.get_param_importances(study)
    except (ValueError, RuntimeError) as err:
        return [f"Not computed yet: {' '.join(str(err).split())}"]
    return ["| param | importance |", "|---|---:|",
            *(f"| `{key}` | {value:.3f} |" for key, value in found.items())]


def _shown(value: Any) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)
