"""Episode seeds and the director's hand-out order."""

import re

import pytest

from learner.config import ConfigError, EpisodePlan, GateCurriculum, load_config
from learner.director import Director
from learner.seeds import STREAMS, episode_seed


def test_streams_are_disjoint_and_test_seeds_ignore_the_run_seed():
    seeds = {s: {episode_seed(s, 7, i) for i in range(500)} for s in STREAMS}
    assert all(len(v) == 500 for v in seeds.values())
    assert not seeds["train"] & seeds["validation"]
    assert not seeds["train"] & seeds["test"]
    assert not seeds["validation"] & seeds["test"]
    assert episode_seed("test", 1, 3) == episode_seed("test", 2, 3)
    assert episode_seed("train", 1, 3) != episode_seed("train", 2, 3)
    assert all(0 <= s < 2**63 for v in seeds.values() for s in v)


def test_gate_curriculum_matches_the_paper():
    curriculum = GateCurriculum(enabled=True)
    assert curriculum.opening_m(0) == 10.0
    assert curriculum.opening_m(49) == 10.0
    assert curriculum.opening_m(50) == 9.5
    assert curriculum.opening_m(599) == 4.5
    assert curriculum.opening_m(600) == 4.0
    assert curriculum.opening_m(999) == 4.0


def test_director_hands_out_each_episode_once_and_reissues_aborted_ones():
    director = Director(EpisodePlan(count=3), run_seed=5)
    first = [director.next_episode(env) for env in range(3)]
    assert [index for index, _ in first] == [0, 1, 2]
    assert director.next_episode(0) is None
    director.episode_aborted(1)
    index, spec = director.next_episode(4)
    assert index == 1 and spec.env == 4 and spec.seed == first[1][1].seed
    for i in range(3):
        director.episode_finished(i, success=True)
    assert director.complete


def test_a_robots_cycle_gives_each_episode_its_team_size_again_when_handed_out_again():
    director = Director(EpisodePlan(count=5, robots=8, robots_cycle=(8, 4)), run_seed=5)
    handed = [director.next_episode(env) for env in range(5)]
    assert [spec.robots for _, spec in handed] == [8, 4, 8, 4, 8]
    director.episode_aborted(3)
    assert director.next_episode(0)[1].robots == 4
    assert Director(EpisodePlan(count=2, robots=6), run_seed=5).next_episode(0)[1].robots == 6


@pytest.mark.parametrize("cycle", [[0, 4], [4, 99]])
def test_a_robots_cycle_the_world_cannot_hold_is_refused_naming_the_key(cycle):
    with pytest.raises(ConfigError, match=r"episodes.robots_cycle: each team size must be in "
                                          r"1\.\.\d+, .*got " + re.escape(str(cycle))):
        load_config(None, {"episodes.robots_cycle": cycle})


ADAPTIVE = EpisodePlan(count=1000, scenario="gate", gate_curriculum=GateCurriculum(
    enabled=True, start_m=6.0, end_m=5.0, step_m=0.5, narrow_on_success=0.75, success_window=4))


def openings(director: Director, count: int) -> list[tuple[int, float]]:
    handed = [director.next_episode(0) for _ in range(count)]
    return [(index, spec.params.gate_opening_m) for index, spec in handed]


def test_an_adaptive_gate_narrows_only_once_the_last_episodes_at_its_opening_succeeded():
    director = Director(ADAPTIVE, run_seed=1)
    first = openings(director, 6)
    assert {opening for _, opening in first} == {6.0}
    for index, success in zip(range(4), [False, True, True, False], strict=True):
        director.episode_finished(index, success)  # 2 of 4: below 0.75 of a full window ...
    assert director.curriculum.current_m == 6.0
    director.episode_finished(4, True)  # ... the window slides: 3 of the last 4
    assert director.curriculum.current_m == 5.5
    later = openings(director, 4)
    assert {opening for _, opening in later} == {5.5}
    director.episode_finished(5, True)  # run at 6 m: it does not count towards 5.5 m
    for index, _ in later:
        director.episode_finished(index, True)
    assert director.curriculum.current_m == 5.0
    for index, _ in openings(director, 8):
        director.episode_finished(index, True)
    assert director.curriculum.current_m == 5.0  # never below end_m


def test_an_adaptive_gate_keeps_an_episodes_opening_when_it_is_handed_out_again_and_on_resume():
    director = Director(ADAPTIVE, run_seed=1)
    (lost, opening), *others = openings(director, 5)
    for index, _ in others:
        director.episode_finished(index, True)
    assert director.curriculum.current_m == 5.5
    director.episode_aborted(lost)
    again = Director(ADAPTIVE, run_seed=1)
    again.load_state_dict(director.state_dict())
    for each in (director, again):
        index, spec = each.next_episode(3)
        assert (index, spec.params.gate_opening_m) == (lost, opening) == (0, 6.0)
        assert openings(each, 1)[0][1] == 5.5
    assert director.state_dict() == again.state_dict()


@pytest.mark.parametrize("key, value, allowed", [("narrow_on_success", 1.5, "in [0, 1]"),
                                                  ("success_window", 0, ">= 1")])
def test_a_bad_adaptive_curriculum_names_its_key(tmp_path, key, value, allowed):
    path = tmp_path / "run.yaml"
    path.write_text(f"episodes: {{scenario: gate, gate_curriculum: {{enabled: true, {key}: {value}}}}}\n")
    with pytest.raises(ConfigError, match=rf"episodes.gate_curriculum.{key} must be {re.escape(allowed)}"):
        load_config(path)
