"""bench.reproduce's comparison: which committed episode a re-run first departs from."""

from __future__ import annotations

import pytest

from bench.reproduce import first_difference, main


def record(episode: int, ret: str = "-10194.26005578041", wall: str = "26.8") -> dict[str, str]:
    return {"episode": str(episode), "seed": str(1000 + episode), "success": "False",
            "return_mean": ret, "wall_s": wall, "loss": ""}


def test_equal_records_but_for_wall_clock_time_reproduce():
    committed = [record(1), record(0)]  # records finish out of order; episodes are matched
    assert first_difference(committed, [record(0, wall="40.1"), record(1)], episodes=2) is None


def test_the_first_differing_episode_and_its_fields_are_named():
    committed = [record(0), record(1), record(2, ret="-9000.0")]
    rerun = [record(0), record(1, ret="-9635.258493065834"), record(2)]
    assert first_difference(committed, rerun, episodes=3) == (1, ["return_mean"])


def test_an_episode_the_rerun_lacks_differs():
    episode, fields = first_difference([record(0), record(1)], [record(0)], episodes=2)
    assert episode == 1 and "seed" in fields and "wall_s" not in fields


def test_a_result_without_its_config_is_refused_in_one_line(tmp_path, capsys):
    records = tmp_path / "nothing-episodes.csv"
    records.write_text("episode,seed\n0,1000\n")
    with pytest.raises(SystemExit) as stop:
        main([str(records)])
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "cannot read config configs/nothing.yaml" in err[-1] and "Traceback" not in "".join(err)
