"""`tether tune`: the space file, the objective read from run directories, and a real search
over real processes — killed, then continued without repeating a finished trial."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.conftest import HANG_S, ROOT, marked_processes, tether, wait_for
from tether.tune.objective import checkpoint_shortfalls, run_outcome, shortfall, trial_shortfall
from tether.tune.space import (
    Objective,
    SpaceError,
    check_runs,
    parse_space,
    run_overrides,
    run_values,
    runs,
    suggest,
)

optuna = pytest.importorskip("optuna")

TINY = ROOT / "tests/data/tune-tiny.yaml"
SEARCH_DEADLINE_S = 240.0


def _tiny() -> dict:
    return yaml.safe_load(TINY.read_text())


@pytest.mark.parametrize(("change", "message"), [
    ({"sampler_sead": 1}, "sampler_sead: unknown key"),
    ({"params": {"algorithm.gamma": {"low": 0.9, "hihg": 0.99}}}, "params.algorithm.gamma.hihg: unknown key"),
    ({"params": {"algorithm.gamma": {"low": 0.99, "high": 0.9}}}, "low must be below high"),
    ({"params": {"algorithm.gamma": {"low": 0.9}}}, "a range needs low and high"),
    ({"params": {"algorithm.n_step": {"choices": [1, 3], "low": 1}}}, "choices go alone"),
    ({"params": {"algorithm.gamma": {"low": 0.0, "high": 0.9, "log": True}}}, "log needs low > 0"),
    ({"params": {"seed": {"choices": [1, 2]}}}, "params: seed is set by the search itself"),
    ({"conditions": {"peek": {"episodes.seed_stream": "test"}}}, "conditions.peek: episodes.seed_stream"),
    ({"conditions": {"open": [1]}}, "conditions.open: expected a mapping"),
    ({"objective": {"measure": "wall_s"}}, "objective.measure: 'wall_s' is not one of"),
    ({"seeds": [1, 1]}, "seeds: at least one, each once"),
])
def test_a_bad_space_file_names_the_key(change, message):
    with pytest.raises(SpaceError, match=message):
        parse_space(_tiny() | change)


def test_every_run_config_is_checked_before_anything_runs():
    bad_key = parse_space(_tiny() | {"params": {"algorithm.learnig_rate": {"low": 1e-4, "high": 1e-3}}})
    with pytest.raises(SpaceError, match="condition open: .*learnig_rate"):
        check_runs(bad_key, ROOT / "configs/ddqn-fast.yaml")
    no_target = parse_space(_tiny() | {"set": {"world.max_ticks": 80}})
    with pytest.raises(SpaceError, match="has no training.stop_when"):
        check_runs(no_target, ROOT / "configs/ddqn-throughput.yaml")


def test_a_trial_draws_every_param_and_a_listed_choice_reaches_the_run_as_a_list():
    space = parse_space(_tiny() | {"conditions": {"open": {}, "big": {"episodes.robots": 8}},
                                   "seeds": [3, 4]})
    trial = optuna.trial.FixedTrial({"algorithm.learning_rate": 5e-4, "algorithm.hidden_sizes": "[32, 32]"})
    values = run_values(space, suggest(trial, space))
    assert values == {"algorithm.learning_rate": 5e-4, "algorithm.hidden_sizes": [32, 32]}
    assert [r.name for r in runs(space)] == ["open-s3", "open-s4", "big-s3", "big-s4"]
    overrides = run_overrides(space, values, runs(space)[3])
    assert overrides["episodes.robots"] == 8 and overrides["seed"] == 4
    assert overrides["episodes.count"] == 2 and overrides["algorithm.hidden_sizes"] == [32, 32]


def _fake_run(run_dir: Path, ticks: list[int], events: list[dict]) -> Path:
    run_dir.mkdir()
    (run_dir / "episodes.jsonl").write_text("".join(json.dumps({"ticks": t, "success": False}) + "\n"
                                                    for t in ticks))
    (run_dir / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    return run_dir


def _checkpoint(episodes: int, rate: float | None = None) -> list[dict]:
    found = [{"event": "checkpoint", "episodes": episodes}]
    if rate is not None:
        found.append({"event": "validated", "episodes": episodes, "success_rate": rate})
    return found


def test_the_objective_counts_ticks_to_the_stopping_checkpoint(tmp_path):
    # Episodes 5 and 6 finished while checkpoint 4 was validated: they count for nothing.
    events = [*_checkpoint(2, 0.25), *_checkpoint(4, 0.9),
              {"event": "stopped_early", "episodes": 4, "success_rate": 0.9}]
    run = _fake_run(tmp_path / "reached", [100, 200, 300, 400, 500, 600], events)
    outcome = run_outcome(run, 0.9, Objective(), budget_episodes=10, max_ticks=1000)
    assert (outcome.reached, outcome.episodes, outcome.ticks, outcome.value) == (True, 4, 1000, 1000.0)
    by_episodes = run_outcome(run, 0.9, Objective(measure="episodes"), 10, 1000)
    assert by_episodes.value == 4.0 and by_episodes.best_validation == 0.9


def test_a_run_that_misses_counts_the_budget_and_a_penalty_for_its_shortfall(tmp_path):
    run = _fake_run(tmp_path / "missed", [1000] * 4, [*_checkpoint(2, 0.2), *_checkpoint(4, 0.6)])
    outcome = run_outcome(run, 0.8, Objective(penalty=2.0), budget_episodes=4, max_ticks=1000)
    assert not outcome.reached and outcome.ticks == 4000
    assert outcome.value == pytest.approx(4 * 1000 * (1 + 2.0 * 0.25))  # best 0.6: 25 % short of 0.8
    never = _fake_run(tmp_path / "never", [1000] * 4, _checkpoint(2) + _checkpoint(4))
    assert run_outcome(never, 0.8, Objective(), 4, 1000).value == 8000.0  # 1 + 1 x (all short)
    assert shortfall(0.95, 0.9) == 0.0 and shortfall(None, 0.5) == 1.0


def test_the_pruner_sees_each_checkpoint_once_its_validation_is_known():
    events = [*_checkpoint(10), *_checkpoint(20, 0.5), *_checkpoint(30), *_checkpoint(40)]
    # Checkpoint 40 may still be validating: held back until the run says more, or ends.
    assert checkpoint_shortfalls(events, 1.0, finished=False) == [(10, 1.0), (20, 0.5), (30, 0.5)]
    assert checkpoint_shortfalls(events, 1.0, finished=True)[-1] == (40, 0.5)
    # Three runs: the first reached its target, the second is half-way, the third to come.
    assert trial_shortfall([0.0], 0.5, runs=3) == pytest.approx(0.5)
    assert trial_shortfall([], 1.0, runs=3) == 1.0


def test_the_command_line_refuses_a_bad_space_in_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_tiny() | {"budget": {"trails": 2}}))
    result = tether("tune", str(bad), "--out", str(tmp_path / "out"), check=False)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().count("\n") == 0 and "budget.trails: unknown key" in result.stderr
    missing = tether("tune", "--report", str(tmp_path / "nowhere"), check=False)
    assert missing.returncode == 2 and "no space.yaml there" in missing.stderr


@pytest.mark.timeout(3 * SEARCH_DEADLINE_S)
@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")  # retried_trial_number
def test_a_killed_search_continues_without_repeating_a_finished_trial(tmp_path):
    out = tmp_path / "search"
    storage = f"sqlite:///{out / 'tune.db'}"
    searcher = subprocess.Popen([sys.executable, "-m", "tether", "tune", str(TINY), "--out", str(out)],
                                cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        # The study exists once the first trial's run has started. Killed once that trial is
        # complete and the second one's run has started: the second is left running.
        _wait_for(lambda: (out / "trials/0000").is_dir(), searcher, "the first trial's run")
        _wait_for(lambda: _complete(optuna.load_study(study_name="tiny", storage=storage))
                  and (out / "trials/0001").is_dir(), searcher, "a complete trial and the next")
        os.killpg(searcher.pid, signal.SIGKILL)  # the searcher only: its runs must follow
        searcher.wait(timeout=HANG_S)
    finally:
        if searcher.poll() is None:
            os.killpg(searcher.pid, signal.SIGKILL)
    first = _complete(optuna.load_study(study_name="tiny", storage=storage))[0]
    _wait_for(lambda: not _search_processes(out), None, "every process of the search to end")

    tether("tune", str(TINY), "--out", str(out), timeout=SEARCH_DEADLINE_S)
    study = optuna.load_study(study_name="tiny", storage=storage)
    complete = _complete(study)
    assert len(complete) == 2
    assert (complete[0].number, complete[0].params, complete[0].value) == (first.number, first.params,
                                                                           first.value)
    assert complete[0].intermediate_values == {2: 1.0}  # its one checkpoint, never validated
    assert {t.state for t in study.trials} <= {optuna.trial.TrialState.COMPLETE,
                                               optuna.trial.TrialState.FAIL}
    killed = [t for t in study.trials if t.state == optuna.trial.TrialState.FAIL]
    assert [t.number for t in killed] == [1]  # left running by the kill, then run again:
    retried = optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number
    assert [retried(t) for t in complete] == [None, 1] and complete[1].params == killed[0].params
    started = [e for e in _lines(out / "trials/0000/open-s100/events.jsonl") if e["event"] == "started"]
    assert len(started) == 1  # the finished trial's run was not run again
    runs_of_first = complete[0].user_attrs["runs"]
    assert runs_of_first["open-s100"]["episodes"] == 2 and not runs_of_first["open-s100"]["reached"]
    assert "## Best trials" in (out / "report.md").read_text()
    assert not _search_processes(out)


def _complete(study) -> list:
    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _search_processes(out: Path) -> list[int]:
    """Processes started for the search in ``out`` (they carry TETHER_TUNE=out)."""
    return marked_processes("TETHER_TUNE", out)


def _wait_for(condition, process: subprocess.Popen | None, what: str) -> None:
    wait_for(condition, process, what, SEARCH_DEADLINE_S)
