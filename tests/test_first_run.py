"""`make run` (python -m tether.first_run): train to an early stop, test that model, plot the
curves and render a video, over real processes, with a config cut to a few short episodes."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import yaml

from learner.run_dir import new_run_dir
from tests.conftest import HANG_S, ROOT

TINY = {"name": "tiny", "seed": 0, "policy": "dqn", "message_log": False, "progress_bar": False,
        "world": {"max_ticks": 60},
        "episodes": {"count": 6, "robots": 2, "scenario": "open"},
        "sims": {"processes": 1, "envs": 2},
        "training": {"checkpoint_every_episodes": 2, "tensorboard": False,
                     "stop_when": {"validation_success": 0.0, "validation_episodes": 2}}}


def first_run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tether.first_run", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=HANG_S)


def test_first_run_trains_to_the_stop_then_tests_plots_and_renders(tmp_path):
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    run_dir = tmp_path / "run"
    result = first_run("--config", str(config), "--run-dir", str(run_dir), "--test-episodes", "3")
    assert result.returncode == 0, result.stderr
    tested = json.loads((run_dir / "test" / "summary.json").read_text())
    assert tested["episodes"] == 3
    assert "Trained checkpoints/episode-00002.pt in " in result.stdout
    assert f"success rate {tested['success_rate']:.1%}" in result.stdout
    assert (run_dir / "curves.png").read_bytes()[:4] == b"\x89PNG"
    assert (run_dir / "episode-0.gif").read_bytes()[:3] == b"GIF"
    assert str(run_dir / "episode-0.gif") in result.stdout


def test_a_config_that_trains_nothing_is_refused_in_one_line(tmp_path):
    result = first_run("--config", "configs/baseline.yaml", "--run-dir", str(tmp_path / "r"))
    assert result.returncode == 2 and not (tmp_path / "r").exists()
    assert result.stderr.strip().splitlines() == [
        "python -m tether.first_run: configs/baseline.yaml: policy baseline learns nothing; "
        "give a config that trains (dqn | ddqn | ddpg | td3)"]


def test_the_default_run_directory_is_under_the_configs_runs_dir(tmp_path):
    (tmp_path / "blocker").write_text("")  # a file: no run directory can be made under it
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY | {"runs_dir": str(tmp_path / "blocker" / "runs")}))
    result = first_run("--config", str(config))
    assert result.returncode == 2
    [line] = result.stderr.strip().splitlines()
    assert line.startswith(f"python -m tether.first_run: {tmp_path / 'blocker' / 'runs'}/tiny-")
    assert line.endswith(": Not a directory")


def test_default_run_directories_made_in_the_same_second_are_distinct(tmp_path, monkeypatch):
    monkeypatch.setattr(time, "strftime", lambda _format: "20261221-120000")
    made = [new_run_dir(tmp_path / "runs", "eval") for _ in range(3)]
    assert [path.name for path in made] == ["eval-20261221-120000", "eval-20261221-120000-2",
                                            "eval-20261221-120000-3"]
    assert all(path.is_dir() and not any(path.iterdir()) for path in made)
