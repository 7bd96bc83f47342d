"""The time-to-target bench's bookkeeping: the training window and when training stops."""

from __future__ import annotations

import json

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
