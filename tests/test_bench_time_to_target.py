"""The time-to-target bench's bookkeeping: the training window and when training stops."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from bench import time_to_target
from bench.time_to_target import MARGIN, WINDOW, margin_checkpoints, trigger_passed, window_rates
from tests.conftest import ROOT


def records(successes: list[bool]) -> list[dict]:
    return [{"episode": i, "success": s, "ticks": 100} for i, s in enumerate(successes)]


def test_the_window_is_the_success_rate_of_the_last_episodes_once_it_is_full():
    rates = window_rates(records([False] * (WINDOW - 1) + [True] * 3))
    assert rates[: WINDOW - 1] == [None] * (WINDOW - 1)
    assert rates[WINDOW - 1 :] == [1 / WINDOW, 2 / WINDOW, 3 / WINDOW]


@pytest.mark.parametrize("margin", [MARGIN, 5])
def test_training_stops_margin_checkpoints_after_the_window_reaches_the_target(tmp_path, margin):
    every = 5
    reached = [True] * WINDOW  # the window is full and at 100 % after episode WINDOW
    for extra, expected in ((margin * every - 1, False), (margin * every, True)):
        (tmp_path / "episodes.jsonl").write_text(
            "".join(json.dumps(r) + "\n" for r in records(reached + [False] * extra)))
        assert trigger_passed(tmp_path, margin * every) is expected
    assert not trigger_passed(tmp_path / "not-started", margin * every)


def test_the_margin_covers_a_greedy_ensemble_so_its_last_checkpoint_is_all_past_the_trigger():
    assert margin_checkpoints(str(ROOT / "configs/dqn.yaml")) == MARGIN
    assert margin_checkpoints(str(ROOT / "configs/dqn-fast.yaml")) == 5 > MARGIN
    assert margin_checkpoints(str(ROOT / "configs/td3-fast.yaml")) == 5


def test_validation_starts_where_the_window_reached_half_and_stops_at_the_target(
        tmp_path, monkeypatch):
    (tmp_path / "config.yaml").write_text("policy: ddqn\n")
    scores = {"episode-00030.pt": 0.8, "episode-00040.pt": 0.95, "episode-00050.pt": 1.0}
    validated = []

    def fake_validate(checkpoint, trained, episodes):
        validated.append(checkpoint.name)
        return {"success_rate": scores.get(checkpoint.name, 0.0)}

    monkeypatch.setattr(time_to_target, "validate", fake_validate)
    written = {10: 60.0, 20: 120.0, 30: 180.0, 40: 240.0, 50: 300.0}
    learning = records([False] * 20 + [True] * 30)  # windows: 0 at 20, 0.5 at 30, 1 at 40
    result = time_to_target.first_validated(
        time_to_target.Training(tmp_path, 320.0, "budget", learning, written), episodes=20)
    assert validated == ["episode-00030.pt", "episode-00040.pt"]
    assert result["reached"] and result["minutes"] == 4.0 and result["episodes"] == 40
    assert result["env_ticks"] == 40 * 100

    validated.clear()
    never = time_to_target.first_validated(
        time_to_target.Training(tmp_path, 320.0, "budget", records([False] * 50), written), 20)
    assert validated == ["episode-00050.pt"] and never["reached"] and never["episodes"] == 50


def test_steadiness_is_the_share_of_later_checkpoints_at_the_target_within_the_span(
        tmp_path, monkeypatch):
    (tmp_path / "config.yaml").write_text("policy: ddqn\n")
    (tmp_path / "checkpoints").mkdir()
    for count in range(10, 80, 10):
        (tmp_path / "checkpoints" / f"episode-{count:05d}.pt").write_bytes(b"")
    scores = {"episode-00030.pt": 0.9, "episode-00040.pt": 0.85, "episode-00050.pt": 1.0,
              "episode-00060.pt": 0.2, "episode-00070.pt": 1.0}
    validated, resumed = [], []

    def fake_validate(checkpoint, trained, episodes):
        validated.append(checkpoint.name)
        return {"success_rate": scores[checkpoint.name]}

    def fake_supervise(argv, budget_s, run_dir, log, past_trigger):
        resumed.append(argv[argv.index("--set") + 1])
        return time_to_target.Training(run_dir, 1.0, "end of run", [])

    monkeypatch.setattr(time_to_target, "validate", fake_validate)
    monkeypatch.setattr(time_to_target, "supervise", fake_supervise)
    training = time_to_target.Training(tmp_path, 320.0, "budget", [], {})
    steady = time_to_target.steadiness(training, after=20, span=40, episodes=20,
                                       log=tmp_path / "log")
    assert resumed == ["episodes.count=60"]
    # 30..60 are after 20 and within 40 episodes of it; 0.9 counts as reaching the target.
    assert validated == ["episode-00030.pt", "episode-00040.pt", "episode-00050.pt",
                         "episode-00060.pt"]
    assert steady["checkpoints"] == 4 and steady["at_target"] == 2 and steady["share"] == 0.5
    assert time_to_target.steady_share({})["share"] is None


def test_seed_figures_are_the_median_and_range_with_a_miss_slower_than_any_success():
    def run(seed, minutes):
        if minutes is None:
            return {"method": "dqn", "mode": "throughput", "seed": seed, "reached": False}
        return {"method": "dqn", "mode": "throughput", "seed": seed, "reached": True,
                "minutes": minutes, "episodes": int(minutes * 20),
                "env_ticks": int(minutes * 90_000)}

    summary = time_to_target.seed_summary([run(0, 9.0), run(1, 4.0), run(2, 6.0)])
    assert summary["reached"] == 3 and summary["seeds"] == [0, 1, 2]
    assert summary["minutes"] == {"median": 6.0, "min": 4.0, "max": 9.0}
    assert summary["env_ticks"]["median"] == 540_000

    one_missed = time_to_target.seed_summary([run(0, 9.0), run(1, None), run(2, 6.0)])
    assert one_missed["reached"] == 2
    assert one_missed["minutes"] == {"median": 9.0, "min": 6.0, "max": None}
    two_missed = time_to_target.seed_summary([run(0, None), run(1, None), run(2, 6.0)])
    assert two_missed["minutes"] == {"median": None, "min": 6.0, "max": None}


def test_bad_seed_counts_are_refused_in_one_line(capsys):
    for argv in (["--seeds", "0"], ["--first-seed", "-1"], ["--steadiness-episodes", "-1"]):
        with pytest.raises(SystemExit) as stop:
            time_to_target.main(argv)
        assert stop.value.code == 2
        assert "--seeds must be at least 1" in capsys.readouterr().err.splitlines()[-1]


def test_the_fast_variants_train_with_their_own_early_stop_off(tmp_path, monkeypatch):
    """All modes stop alike, by the bench's trigger; a fast config's stop_when would end the run
    at its own validation instead."""
    runs, triggers = [], []

    def fake_supervise(argv, budget_s, run_dir, log, past_trigger):
        runs.append(argv)
        triggers.append(past_trigger)
        return time_to_target.Training(run_dir, 1.0, "end of run", [])

    monkeypatch.setattr(time_to_target, "supervise", fake_supervise)
    config = time_to_target.config_path("ddqn", "fast")
    assert config == "configs/ddqn-fast.yaml" and (ROOT / config).is_file()
    time_to_target.train(config, 10, 5, 60.0, tmp_path / "run", tmp_path / "log", seed=2)
    argv = runs[0]
    sets = [argv[i + 1] for i, arg in enumerate(argv) if arg == "--set"]
    assert argv[argv.index("--config") + 1] == config
    assert "training.stop_when=null" in sets and "seed=2" in sets
    assert triggers == [5 * 10]


def test_a_mode_without_the_methods_config_is_refused_by_name(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(time_to_target.CONFIGS, "fast", f"{tmp_path}/{{}}-fast.yaml")
    (tmp_path / "dqn-fast.yaml").write_text("policy: dqn\n")
    with pytest.raises(SystemExit) as stop:
        time_to_target.main(["--methods", "dqn", "td3", "--modes", "fast"])
    assert stop.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1].endswith(
        f"no such config: {tmp_path}/td3-fast.yaml")


def test_the_results_file_names_the_code_and_machine_that_made_it(tmp_path, monkeypatch):
    def fake_measure(method, mode, seed, *_):
        return {"method": method, "mode": mode, "seed": seed, "reached": True, "minutes": 1.0 + seed,
                "episodes": 60, "env_ticks": 1000, "trained_min": 2.0, "stopped_by": "window"}

    monkeypatch.setattr(time_to_target, "baseline_validation", lambda episodes: 1.0)
    monkeypatch.setattr(time_to_target, "measure", fake_measure)
    out = tmp_path / "ttt.json"
    time_to_target.main(["--methods", "dqn", "--modes", "fast", "--seeds", "3", "--out", str(out)])
    written = json.loads(out.read_text())
    assert written["complete"] is True
    assert written["provenance"]["code"]["commit"] and written["provenance"]["machine"]["cores"]
    assert written["summary"][0]["minutes"] == {"median": 2.0, "min": 1.0, "max": 3.0}


def test_first_seed_trains_the_seeds_from_it(tmp_path, monkeypatch):
    trained = []

    def fake_measure(method, mode, seed, *_):
        trained.append(seed)
        return {"method": method, "mode": mode, "seed": seed, "reached": False, "minutes": None,
                "episodes_trained": 40, "trained_min": 2.0, "stopped_by": "budget"}

    monkeypatch.setattr(time_to_target, "baseline_validation", lambda episodes: 1.0)
    monkeypatch.setattr(time_to_target, "measure", fake_measure)
    out = tmp_path / "ttt.json"
    time_to_target.main(["--methods", "dqn", "--modes", "fast", "--first-seed", "1", "--seeds", "2",
                         "--out", str(out)])
    assert trained == [1, 2] and json.loads(out.read_text())["seeds"] == [1, 2]


def test_each_seed_is_written_as_it_lands_so_a_bench_that_dies_keeps_it(tmp_path, monkeypatch):
    def fake_measure(method, mode, seed, *_):
        if seed == 1:
            raise RuntimeError("the second seed's validation did not start")
        return {"method": method, "mode": mode, "seed": seed, "reached": True, "minutes": 1.5,
                "episodes": 60, "env_ticks": 1000, "trained_min": 2.0, "stopped_by": "window"}

    monkeypatch.setattr(time_to_target, "baseline_validation", lambda episodes: 1.0)
    monkeypatch.setattr(time_to_target, "measure", fake_measure)
    out = tmp_path / "ttt.json"
    with pytest.raises(RuntimeError, match="second seed"):
        time_to_target.main(["--methods", "dqn", "--modes", "fast", "--seeds", "2", "--out", str(out)])
    written = json.loads(out.read_text())
    assert written["complete"] is False and [r["seed"] for r in written["results"]] == [0]
    assert written["summary"][0]["minutes"] == {"median": 1.5, "min": 1.5, "max": 1.5}


def test_an_interrupted_bench_stops_the_training_run_it_started(tmp_path, monkeypatch):
    started = []
    real_popen = subprocess.Popen

    def popen(*args, **kwargs):
        started.append(real_popen(*args, **kwargs))
        return started[-1]

    def interrupt(*_args):
        raise KeyboardInterrupt  # Ctrl-C while the bench waits on its run

    monkeypatch.setattr(subprocess, "Popen", popen)
    monkeypatch.setattr(time_to_target, "trigger_passed", interrupt)
    with pytest.raises(KeyboardInterrupt):
        # A stand-in for a training run: it waits for a signal, so only _stop can end it.
        time_to_target.supervise([sys.executable, "-c", "import signal; signal.pause()"], 600,
                                 tmp_path, tmp_path / "log", past_trigger=MARGIN)
    assert started[0].poll() is not None  # stopped and reaped, not left running on its own
