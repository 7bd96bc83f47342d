"""The examples run end to end: a few hundred training steps, then a greedy evaluation line."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from tests.conftest import HANG_S, ROOT

SHORT = ["--total-steps", "300", "--worlds", "2", "--max-ticks", "100",
         "--eval-episodes", "2", "--eval-max-ticks", "100"]
SELECT = ["--select-every", "150", "--select-episodes", "2"]
RESULT = re.compile(r"^result: success_rate=(\d\.\d{3}) episodes=2 ", re.MULTILINE)


@pytest.mark.parametrize(("script", "options"), [("examples/cleanrl_dqn.py", SELECT),
                                                  ("examples/sb3_dqn.py", [])])
def test_example_trains_and_prints_its_success_rate(script, options):
    done = subprocess.run([sys.executable, script, *SHORT, *options], cwd=ROOT, capture_output=True,
                          text=True, timeout=HANG_S)
    assert done.returncode == 0, done.stderr
    match = RESULT.search(done.stdout)
    assert match, done.stdout
    assert 0.0 <= float(match.group(1)) <= 1.0


def test_sb3_adapter_refuses_failures():
    done = subprocess.run([sys.executable, "-c", "import sys; sys.argv[1:] = []; "
                           "from examples.sb3_dqn import SB3Robots; SB3Robots(1, 0, failures=0.5)"],
                          cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    assert done.returncode != 0 and "failures=0" in done.stderr


@pytest.mark.parametrize("model", ["dqn-fast-open-4.pt", "td3-fast-open-4.pt"])  # 9 actions, a Box
def test_failure_modes_prints_each_greedy_episode_and_a_count(tmp_path, model):
    out = tmp_path / "endings.json"
    done = subprocess.run([sys.executable, "examples/failure_modes.py", f"models/{model}",
                           "--episodes", "1", "--max-ticks", "50", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    assert done.returncode == 0, done.stderr
    assert "result: success=0 wall=0 slow=1 failed=0 episodes=1" in done.stdout
    (episode,) = json.loads(out.read_text())["episodes"]
    assert episode["ticks"] == 50 and episode["ending"] == "slow" and episode["robots"] == 4
    assert 0.0 < episode["mean_speed_cm_s"] < 10.0  # the robots' top speed is 10 cm/s
    assert -10.0 <= episode["wheel_forward_cm_s"] <= 10.0 and episode["wheel_forward_cm_s"] != 0.0
    assert -1.0 <= episode["facing_goal"] <= 1.0
    assert -4.0 <= episode["mean_reward"] <= -1.0  # -2 + cos(theta) - mean(p), p in [0, 1]
    discounts = 0.99 ** np.arange(50)  # both fast models' gamma
    assert -4.0 * discounts.sum() <= episode["discounted_return"] <= -1.0 * discounts.sum()


def test_failure_modes_plays_a_team_other_than_the_trained_one(tmp_path):
    out = tmp_path / "endings.json"
    done = subprocess.run([sys.executable, "examples/failure_modes.py", "models/dqn-fast-open-4.pt",
                           "--episodes", "1", "--max-ticks", "20", "--robots", "6", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=HANG_S)
    assert done.returncode == 0, done.stderr
    assert json.loads(out.read_text())["episodes"][0]["robots"] == 6


def test_failure_modes_tells_a_wall_from_a_slow_time_out():
    from examples.failure_modes import WALL_TICKS, classify

    pinned = np.tile([-3.0, -4.5], (WALL_TICKS + 1, 1))  # held against the bottom wall
    crawling = np.linspace([-7.0, 0.0], [-2.0, 0.0], 4500)
    assert classify(pinned, success=False, timed_out=True) == "wall"
    assert classify(pinned[:WALL_TICKS], success=False, timed_out=True) == "slow"
    assert classify(crawling, success=False, timed_out=True) == "slow"
    assert classify(crawling, success=False, timed_out=False) == "failed"
    assert classify(pinned, success=True, timed_out=False) == "success"
