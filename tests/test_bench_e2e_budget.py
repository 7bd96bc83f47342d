"""bench.e2e_budget's arithmetic: the parts of the eval's wall time add up to it, from the
learner's clocks and the simulator measured alone."""

from __future__ import annotations

import pytest

from bench import e2e_budget


def test_the_parts_add_up_to_the_wall_time_and_bound_the_rate(monkeypatch, capsys):
    stats = {"serving_s": 9.0, "waiting_s": 6.0, "messages_in": 1000}
    monkeypatch.setattr(e2e_budget, "timed_eval", lambda tree: (10.0, 200_000, stats))
    monkeypatch.setattr(e2e_budget, "throughput", lambda *args: {"cpu": 100_000.0})
    figures = e2e_budget.main(["--repeats", "2"])
    parts = {key: figures[key] for key in e2e_budget.PARTS}
    assert parts == {"startup_s": 1.0, "learner_s": 3.0, "stepping_s": 2.0, "sim_rest_s": 4.0}
    assert sum(parts.values()) == figures["wall_s"]
    assert figures["rate"] == 20_000 and figures["ceiling"] == pytest.approx(200_000 / 6)
    table = capsys.readouterr().out
    assert "the learner's own work" in table and "0.33x the simulator alone" in table


def test_bad_repeats_are_refused_before_measuring(monkeypatch, capsys):
    def measured(*args, **kwargs):
        raise AssertionError("a measurement started")

    monkeypatch.setattr(e2e_budget, "timed_eval", measured)
    with pytest.raises(SystemExit) as stop:
        e2e_budget.main(["--repeats", "0"])
    assert stop.value.code == 2
    assert "--repeats must be at least 1" in capsys.readouterr().err.splitlines()[-1]
