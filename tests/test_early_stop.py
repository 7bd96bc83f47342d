"""training.stop_when: a run validates its checkpoints as they are written and stops at the
target, over real processes; a bad stop_when is refused in one line before any process starts."""

from __future__ import annotations

import json

import pytest

from learner.checkpoint import load_checkpoint
from learner.config import load_config
from learner.director import Director
from learner.early_stop import EarlyStop
from learner.records import EventWriter, read_events, read_records
from tests.compare import assert_identical
from tests.conftest import tether

FAST = ["--config", "configs/dqn.yaml", "--set", "world.max_ticks=60",
        "--set", "episodes.robots=2", "--set", "episodes.count=6",
        "--set", "training.checkpoint_every_episodes=2", "--set", "progress_bar=false",
        "--set", "training.tensorboard=false", "--set", "sims.envs=2"]


def test_a_reachable_target_stops_at_the_first_checkpoint(tmp_path):
    run_dir = tmp_path / "run"
    tether("run", *FAST, "--run-dir", str(run_dir),
           "--set", "training.stop_when={validation_success: 0.0, validation_episodes: 2}")
    events = read_events(run_dir)
    validated = [e for e in events if e["event"] == "validated"]
    stopped = [e for e in events if e["event"] == "stopped_early"]
    assert [(e["episodes"], e["model"]) for e in validated] == [(2, "episode-00002.pt")]
    assert validated[0]["validation_episodes"] == 2 and validated[0]["seconds"] > 0
    assert 0 < validated[0]["mean_ticks"] <= 60  # world.max_ticks
    assert [(e["episodes"], e["model"]) for e in stopped] == [(2, "episode-00002.pt")]
    # Nothing after the stop: no more records, checkpoints or resume points.
    assert len(read_records(run_dir)) == 2
    assert sorted(p.name for p in (run_dir / "checkpoints").glob("episode-*.pt")) == [
        "episode-00002.pt"]
    assert load_checkpoint(run_dir / "checkpoints" / "resume.pt")["records"] == 2
    # The stopped run is selectable as any other.
    tether("select", str(run_dir), "--episodes", "1")
    assert (run_dir / "best.pt").is_file()


def test_a_stopped_run_killed_before_its_summary_resumes_to_the_same_stop(tmp_path):
    run_dir = tmp_path / "run"
    tether("run", *FAST, "--run-dir", str(run_dir),
           "--set", "training.stop_when={validation_success: 0.0, validation_episodes: 2}")
    (run_dir / "summary.json").unlink()
    tether("run", "--resume", str(run_dir))
    assert len(read_records(run_dir)) == 2 and (run_dir / "summary.json").is_file()
    assert [e["episodes"] for e in read_events(run_dir) if e["event"] == "stopped_early"] == [2]
    assert not (run_dir / "checkpoints" / "episode-00004.pt").exists()
    tether("run", "--resume", str(run_dir))  # a finished run resumed trains on, to its next stop
    assert [e["episodes"] for e in read_events(run_dir) if e["event"] == "stopped_early"] == [2, 4]


def test_validating_leaves_the_training_bit_for_bit_as_without(tmp_path):
    """One simulator (lockstep): the same records and weights with and without validations."""
    tether("run", *FAST, "--run-dir", str(tmp_path / "plain"))
    tether("run", *FAST, "--run-dir", str(tmp_path / "validated"),
           "--set", "training.stop_when={validation_success: 1.0, validation_episodes: 1}")
    validated = [e["episodes"] for e in read_events(tmp_path / "validated")
                 if e["event"] == "validated"]
    assert validated == [2, 4, 6]

    def records(name):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in read_records(tmp_path / name)]

    assert records("validated") == records("plain")
    for model in ("episode-00002.pt", "episode-00006.pt"):
        assert_identical(*(load_checkpoint(tmp_path / name / "checkpoints" / model)["algorithm"]
                           for name in ("plain", "validated")))


def _early_stop(tmp_path, successes: list[bool], rate: float, mean_ticks: float = 1000.0, **rule):
    """An EarlyStop over a run directory holding these training records, whose validation
    (faked: no processes) answers ``rate`` and ``mean_ticks``."""
    run_dir = tmp_path / "run"
    run_dir.mkdir(exist_ok=True)  # it may hold the events of a killed run
    (run_dir / "episodes.jsonl").write_text(
        "".join(json.dumps({"success": s}) + "\n" for s in successes))
    config = load_config("configs/dqn.yaml", {"training.stop_when": rule})
    director = Director(config.episodes, config.seed)
    for _ in successes:
        director.episode_finished(director.next_episode(0)[0], success=True)
    calls = []
    events = EventWriter(run_dir)
    stop = EarlyStop(config, run_dir, director, events,
                     validate=lambda *args: calls.append(args) or {"success_rate": rate,
                                                                 "mean_ticks": mean_ticks})
    return stop, director, calls, events


def test_only_checkpoints_after_enough_training_successes_are_validated(tmp_path):
    stop, director, calls, events = _early_stop(
        tmp_path, [True] * 4 + [False, True, False, False], rate=1.0,
        validation_success=0.9, training_success=0.5)
    stop.checkpoint_written(tmp_path / "run" / "episode-00008.pt", since=4)  # 1 of the last 4
    assert not calls and not director.stopped
    stop.checkpoint_written(tmp_path / "run" / "episode-00008.pt", since=8)  # 5 of 8
    assert len(calls) == 1 and director.stopped and director.next_episode(0) is None
    events.close()
    assert [e["event"] for e in read_events(tmp_path / "run")] == ["validated", "stopped_early"]


def test_a_checkpoint_below_the_target_trains_on(tmp_path):
    stop, director, calls, events = _early_stop(tmp_path, [True] * 4, rate=0.85,
                                                validation_success=0.9, validation_episodes=7)
    stop.checkpoint_written(tmp_path / "run" / "episode-00004.pt", since=4)
    assert calls[0][2] == 7 and not director.stopped and not director.complete
    events.close()
    [validated] = read_events(tmp_path / "run")
    assert (validated["event"], validated["success_rate"], validated["episodes"]) == (
        "validated", 0.85, 4)


def test_a_checkpoint_at_the_target_but_slower_than_the_ticks_limit_trains_on(tmp_path):
    stop, director, calls, events = _early_stop(tmp_path, [True] * 4, rate=1.0, mean_ticks=2400.0,
                                                validation_success=0.9, validation_mean_ticks=2000)
    stop.checkpoint_written(tmp_path / "run" / "episode-00004.pt", since=4)
    assert len(calls) == 1 and not director.stopped
    events.close()
    [validated] = read_events(tmp_path / "run")
    assert (validated["success_rate"], validated["mean_ticks"]) == (1.0, 2400.0)


def test_a_checkpoint_at_the_target_and_within_the_ticks_limit_stops(tmp_path):
    stop, director, _, events = _early_stop(tmp_path, [True] * 4, rate=1.0, mean_ticks=2000.0,
                                            validation_success=0.9, validation_mean_ticks=2000)
    stop.checkpoint_written(tmp_path / "run" / "episode-00004.pt", since=4)
    assert director.stopped
    events.close()
    stopped = [e for e in read_events(tmp_path / "run") if e["event"] == "stopped_early"]
    assert [(e["model"], e["mean_ticks"]) for e in stopped] == [("episode-00004.pt", 2000.0)]


def _before_the_kill(tmp_path, *events: tuple[str, dict]) -> None:
    """Events that the run wrote before it was killed, at its checkpoint at episode 4."""
    (tmp_path / "run").mkdir()
    writer = EventWriter(tmp_path / "run")
    for event, fields in events:
        writer.write(event, episodes=4, model="episode-00004.pt", **fields)
    writer.close()


@pytest.mark.parametrize(("before", "validates", "stops"), [
    ([("checkpoint", {})], True, True),  # killed while validating: validated now
    ([("checkpoint", {}), ("validated", {"success_rate": 0.5})], False, False),  # trains on
    ([("checkpoint", {}), ("validated", {"success_rate": 1.0}),  # killed before its summary
      ("stopped_early", {"success_rate": 1.0})], False, True),
])
def test_a_resumed_run_takes_up_its_last_checkpoint_where_the_killed_one_left_it(
        tmp_path, before, validates, stops):
    _before_the_kill(tmp_path, *before)
    stop, director, calls, events = _early_stop(tmp_path, [True] * 4, rate=1.0,
                                                validation_success=0.9)
    stop.resumed_at(tmp_path / "run" / "episode-00004.pt", since=4)
    assert (len(calls) == 1) == validates and director.stopped == stops


@pytest.mark.parametrize(("value", "words"), [
    ("{validation_sucess: 0.9}", "training.stop_when.validation_sucess: unknown key (allowed: "
                                 "training_success, validation_episodes, validation_mean_ticks, "
                                 "validation_success)"),
    ("{validation_episodes: 5}", "training.stop_when.validation_success: required key is missing"),
    ("{validation_success: 90}", "validation_success must be in [0, 1]"),
    ("{validation_success: 0.9, validation_episodes: 0}", "validation_episodes must be >= 1"),
    ("{validation_success: 0.9, validation_mean_ticks: 0}", "validation_mean_ticks must be >= 1"),
])
def test_a_bad_stop_when_is_refused_in_one_line(tmp_path, value, words):
    result = tether("run", "--config", "configs/dqn.yaml", "--run-dir", str(tmp_path / "run"),
                    "--set", f"training.stop_when={value}", check=False)
    assert result.returncode == 2
    assert words in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_stop_when_needs_a_run_that_trains(tmp_path):
    result = tether("run", "--config", "configs/baseline.yaml", "--run-dir", str(tmp_path / "r"),
                    "--set", "training.stop_when={validation_success: 0.9}", check=False)
    assert result.returncode == 2 and "training.stop_when: only a run that trains" in result.stderr
