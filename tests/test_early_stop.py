"""training.stop_when: a run validates its checkpoints as they are written and stops at the
target, over real processes; a bad stop_when is refused in one line before any process starts."""

from __future__ import annotations

import pytest

from learner.checkpoint import load_checkpoint
from learner.records import read_events, read_records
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
    assert [(e["episodes"], e["model"]) for e in stopped] == [(2, "episode-00002.pt")]
    # Nothing after the stop: no more records, checkpoints or resume points.
    assert len(read_records(run_dir)) == 2
    assert sorted(p.name for p in (run_dir / "checkpoints").glob("episode-*.pt")) == [
        "episode-00002.pt"]
    assert load_checkpoint(run_dir / "checkpoints" / "resume.pt")["records"] == 2
    # The stopped run is selectable as any other.
    tether("select", str(run_dir), "--episodes", "1")
    assert (run_dir / "best.pt").is_file()


def test_an_unreachable_gate_validates_nothing_and_trains_every_episode(tmp_path):
    run_dir = tmp_path / "run"
    tether("run", *FAST, "--run-dir", str(run_dir), "--set",
           "training.stop_when={validation_success: 0.9, training_success: 1.0}")
    assert len(read_records(run_dir)) == 6
    assert not [e for e in read_events(run_dir) if e["event"] in ("validated", "stopped_early")]


@pytest.mark.parametrize(("value", "words"), [
    ("{validation_sucess: 0.9}", "training.stop_when.validation_sucess: unknown key (allowed: "
                                 "training_success, validation_episodes, validation_success)"),
    ("{validation_episodes: 5}", "training.stop_when.validation_success: required key is missing"),
    ("{validation_success: 90}", "validation_success must be in [0, 1]"),
    ("{validation_success: 0.9, validation_episodes: 0}", "validation_episodes must be >= 1"),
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
