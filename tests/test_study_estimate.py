"""A study's cost estimate plans a method it has no update rate for (an algorithm added since)
at the documented default, rather than failing."""

from tests.conftest import ROOT
from tether.study.estimate import DEFAULT_UPDATE_MS, estimate_s
from tether.study.spec import cells, parse_study


def study(update_ms):
    return parse_study({
        "name": "tiny", "methods": ["ddqn"],
        "training": {"ddqn": {"config": "configs/ddqn-throughput.yaml"}},
        "conditions": {"open": {}}, "selection": {"episodes": 1}, "test_episodes": 2,
        "experiments": {"e": {"train": ["4r-open"], "test": [{}]}},
        "estimate": {"update_ms": update_ms},
    })


def test_a_method_without_an_update_rate_is_planned_at_the_default():
    unrated, rated = study({"dqn": 1.1}), study({"ddqn": DEFAULT_UPDATE_MS})
    cell, twin = cells(unrated)[0], cells(rated)[0]
    assert estimate_s(ROOT, unrated, cell, None) == estimate_s(ROOT, rated, twin, None) > 0
