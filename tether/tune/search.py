"""The search: an Optuna study in RDB storage, and the searchers that run its trials.

The storage is the search: every trial's params, intermediate values, state and user attrs
are in it, so a killed search continues with the same command and any number of searchers —
``--jobs`` processes here, or `tether tune` on other machines with the same ``--storage`` —
share one search. Optuna's own parallelism (several processes on one storage), not Ray: TPE
needs every finished trial of every searcher, which the storage gives it anyway, and a searcher
needs nothing but the storage and a checkout (docs/tuning.md, Parallel and cluster searches).

A trial whose searcher died is run again with the same params (``retries`` times): at once
when its searcher was a process of this machine that is gone, by Optuna's heartbeat
(``RDBStorage(heartbeat_interval=...)`` with ``RetryHeartbeatStaleTrialCallback``) when it was another
machine's; one interrupted (Ctrl-C, SIGTERM) is queued again before it ends.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import yaml
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.study import MaxTrialsCallback
from optuna.trial import TrialState

from learner.atomic import write_text_atomically
from learner.config import ConfigError, read_config
from tether.lifetime import ending_with_this_process, stop_process_group
from tether.tune.space import Space, SpaceError, check_runs, load_space
from tether.tune.trial import STOP_WAIT_S, RunFailed, train_trial

STORAGE_FILE = "tune.db"
SPACE_FILE = "space.yaml"
BASE_FILE = "base.yaml"
TUNE_ENV = "TETHER_TUNE"
"""Set, to the search directory, in every process a search starts: how to find them all."""
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)
SQLITE_WAIT_S = 60.0
"""How long a searcher waits for another's write to an SQLite storage before it errs."""


def storage_url(out: Path, storage: str | None) -> str:
    """``storage``, or the SQLite file in the search directory."""
    return storage or f"sqlite:///{(out / STORAGE_FILE).resolve()}"


def open_storage(url: str, space: Space) -> RDBStorage:
    engine = {"connect_args": {"timeout": SQLITE_WAIT_S}} if url.startswith("sqlite:") else None
    with warnings.catch_warnings():  # the heartbeat and the retry are marked experimental
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return RDBStorage(url, engine_kwargs=engine, heartbeat_interval=space.heartbeat_s,
                          heartbeat_stale_trial_callback=_retry(space))


def _retry(space: Space) -> RetryHeartbeatStaleTrialCallback:
    """What queues a failed trial again with its params, up to ``retries`` times."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return RetryHeartbeatStaleTrialCallback(max_retry=space.retries)


def prepare(out: Path, space_path: Path) -> tuple[Space, dict[str, Any]]:
    """Check the space and every run config it makes, then keep the space and its base config
    (merged over the files it extends, so that the copy stands alone) in ``out`` (the runs start
    from that copy); refuse a directory that holds another space."""
    space, data = load_space(space_path)
    try:
        base_text = yaml.safe_dump(read_config(space.base), sort_keys=False)
    except ConfigError as err:
        raise SpaceError(f"{space_path}: base: {err}") from None
    out.mkdir(parents=True, exist_ok=True)
    files = {SPACE_FILE: json.dumps(data, indent=2, sort_keys=True), BASE_FILE: base_text}
    for name, text in files.items():
        if (out / name).is_file() and (out / name).read_text() != text:
            raise SpaceError(f"{out} holds a search whose {name} differs from this one's: continue "
                             "it with the same space file, or choose another --out")
    for name, text in files.items():
        write_text_atomically(out / name, text)
    check_runs(space, out / BASE_FILE)
    return space, {"space": data, "base": base_text}


def open_study(space: Space, storage: RDBStorage, resolved: dict[str, Any], worker: int) -> optuna.Study:
    """The space's study in ``storage``, created if new; refused if it holds another space.
    The sampler's seed comes from the space, the searcher's index and the trials stored, so
    searchers side by side, and a continued search, never repeat one another's draws."""
    study = optuna.create_study(study_name=space.name, storage=storage, direction="minimize",
                                load_if_exists=True)
    stored = study.user_attrs.get("space")
    if stored is None:
        study.set_user_attr("space", resolved)
    elif stored != json.loads(json.dumps(resolved)):
        raise SpaceError(f"the storage holds a study {space.name!r} with another search space or "
                         "base config: rename the space (name:) or use another --storage")
    seed = np.random.SeedSequence([space.sampler.seed, worker, len(study.trials)]).generate_state(1)[0]
    sampler = optuna.samplers.TPESampler(seed=int(seed), n_startup_trials=space.sampler.startup_trials)
    pruner = (optuna.pruners.NopPruner() if space.pruner.kind == "none" else optuna.pruners.MedianPruner(
        n_startup_trials=space.pruner.startup_trials, n_warmup_steps=space.pruner.warmup_steps))
    return optuna.load_study(study_name=space.name, storage=storage, sampler=sampler, pruner=pruner)


def search(out: Path, space_path: Path, storage: str | None, trials: int | None, worker: int) -> int:
    """Run trials of the space in this process until ``trials`` (or the budget's) have
    finished, counting every searcher's; 0 when none of this process's failed."""
    out = out.resolve()
    space, resolved = prepare(out, space_path)
    os.environ[TUNE_ENV] = str(out)
    store = open_storage(storage_url(out, storage), space)
    study = open_study(space, store, resolved, worker)
    retry_abandoned(study, store, space)
    budget = trials or space.budget.trials
    left = budget - len(study.get_trials(deepcopy=False, states=FINISHED))
    if left <= 0:
        print(f"tune {space.name}: {budget} trials finished already", flush=True)
        return 0
    print(f"tune {space.name}: {left} of {budget} trials to run, storage {store.url}", flush=True)
    failures: list[int] = []

    def objective(trial: optuna.Trial) -> float:
        trial.set_user_attr("searcher", _searcher())
        try:
            return train_trial(trial, space, out, out / BASE_FILE)
        except RunFailed:
            failures.append(trial.number)
            raise
        except (KeyboardInterrupt, SystemExit):  # Ctrl-C, SIGTERM: run it again later
            running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
            _retry(space)(study, next(t for t in running if t.number == trial.number))
            raise KeyboardInterrupt from None

    study.optimize(objective, n_trials=left, catch=(RunFailed,), gc_after_trial=False,
                   callbacks=[MaxTrialsCallback(budget, states=FINISHED)])
    return 1 if failures else 0


def search_in_parallel(out: Path, space_path: Path, storage: str | None, trials: int | None,
                       jobs: int) -> int:
    """``jobs`` searchers side by side, each `tether tune --worker K` on the same storage (the
    study is created first, so they never race to create it)."""
    out = out.resolve()
    space, resolved = prepare(out, space_path)
    os.environ[TUNE_ENV] = str(out)
    url = storage_url(out, storage)
    open_study(space, open_storage(url, space), resolved, worker=0)
    argv = [sys.executable, "-m", "tether", "tune", str(space_path), "--out", str(out), "--storage", url,
            *(["--trials", str(trials)] if trials else [])]
    workers = [subprocess.Popen([*argv, "--worker", str(k)], stdin=subprocess.DEVNULL,
                                start_new_session=True, preexec_fn=ending_with_this_process())
               for k in range(jobs)]
    try:
        return max(worker.wait() for worker in workers)
    finally:
        for worker in workers:
            stop_process_group(worker, STOP_WAIT_S)


def retry_abandoned(study: optuna.Study, storage: RDBStorage, space: Space) -> None:
    """Fail, and queue again with the same params, the running trials whose searcher was a
    process of this machine that is gone (killed outright): no need to wait for their
    heartbeat to go stale."""
    study_id = storage.get_study_id_from_name(space.name)
    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        host, _, pid = str(trial.user_attrs.get("searcher", "")).rpartition(":")
        if host != socket.gethostname() or not pid.isdigit() or _alive(int(pid)):
            continue
        trial_id = storage.get_trial_id_from_study_id_trial_number(study_id, trial.number)
        try:
            if not storage.set_trial_state_values(trial_id, TrialState.FAIL):
                continue
        except optuna.exceptions.UpdateFinishedTrialError:  # another searcher got there first
            continue
        print(f"tune {space.name}: trial {trial.number} was left running by a killed search; "
              "running it again", flush=True)
        _retry(space)(study, storage.get_trial(trial_id))


def _searcher() -> str:
    """Which process runs a trial: HOST:PID."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _alive(pid: int) -> bool:
    """Whether a `tether tune` process ``pid`` still runs (a reused pid runs something else)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        return b"tether" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return not Path("/proc").is_dir()
