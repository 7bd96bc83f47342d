"""Episode seeds and the director's hand-out order."""

from learner.config import EpisodePlan, GateCurriculum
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
        director.episode_finished(i)
    assert director.complete
