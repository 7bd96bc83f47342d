"""What `tether tune` does with its arguments: search (in one process or ``--jobs``), or only
summarise a search (``--report``)."""

from __future__ import annotations

from pathlib import Path

from tether.tune.space import SpaceError


def tune_command(space_path: Path | None, out: Path | None, *, storage: str | None,
                 trials: int | None, jobs: int, worker: int, report: Path | None) -> int:
    if report is not None:
        if space_path or out or trials or jobs != 1:
            raise SpaceError("--report DIR summarises a search directory alone: drop the other "
                             "arguments but --storage")
        return summarise(report, storage)
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise SpaceError("tether tune needs Optuna: pip install -e '.[tune]'") from None
    if space_path is None or out is None:
        raise SpaceError("tether tune needs a search-space file and --out DIR "
                         "(e.g. tether tune configs/tune/dqn.yaml --out tunes/dqn)")
    from tether.tune.search import search, search_in_parallel

    if jobs > 1:
        status = search_in_parallel(out, space_path, storage, trials, jobs)
    else:
        status = search(out, space_path, storage, trials, worker)
    summarise(out, storage)
    return status


def summarise(out: Path, storage: str | None) -> int:
    import optuna

    from tether.tune.report import write_report
    from tether.tune.search import SPACE_FILE, open_storage, storage_url
    from tether.tune.space import load_space

    if not (out / SPACE_FILE).is_file():
        raise SpaceError(f"{out}: no {SPACE_FILE} there, so no search to summarise")
    space, _ = load_space(out / SPACE_FILE)
    try:
        study = optuna.load_study(study_name=space.name,
                                  storage=open_storage(storage_url(out.resolve(), storage), space))
    except KeyError:
        raise SpaceError(f"the storage holds no search {space.name!r} (give the --storage the "
                         "search used)") from None
    path = write_report(out, study, space.objective.measure)
    complete = [t for t in study.get_trials(deepcopy=False) if t.value is not None]
    best = min(complete, key=lambda t: t.value) if complete else None
    print(f"tether tune: {len(study.trials)} trials in {space.name}"
          + (f", best trial {best.number} at {best.value:,.0f}" if best else "")
          + f"; summary in {path}", flush=True)
    return 0
