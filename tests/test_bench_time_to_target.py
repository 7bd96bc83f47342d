"""The time-to-target bench's bookkeeping: the training window and when training stops."""

from __future__ import annotations

import json

from bench import time_to_target
from bench.time_to_target import MARGIN, WINDOW, trigger_passed, window_rates


def records(successes: list[bool]) -> list[dict]:
    return [{"episode": i, "success": s, "ticks": 100} for i, s in enumerate(successes)]


def test_the_window_is_the_success_rate_of_the_last_episodes_once_it_is_full():
    rates = window_rates(records([False] * (WINDOW - 1) + [True] * 3))
    assert rates[: WINDOW - 1] == [None] * (WINDOW - 1)
    assert rates[WINDOW - 1 :] == [1 / WINDOW, 2 / WINDOW, 3 / WINDOW]


def test_training_stops_margin_checkpoints_after_the_window_reaches_the_target(tmp_path):
    every = 5
    reached = [True] * WINDOW  # the window is full and at 100 % after episode WINDOW
    for extra, expected in ((MARGIN * every - 1, False), (MARGIN * every, True)):
        (tmp_path / "episodes.jsonl").write_text(
            "".join(json.dumps(r) + "\n" for r in records(reached + [False] * extra)))
        assert trigger_passed(tmp_path, every) is expected
    assert not trigger_passed(tmp_path / "not-started", every)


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
