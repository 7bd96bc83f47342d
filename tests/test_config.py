"""The experiment config refuses what it does not understand, naming the key."""

import pytest

from learner.config import ConfigError, load_config, parse_yaml
from tests.conftest import ROOT


def write(tmp_path, text):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    return path


def test_defaults_are_the_paper_world():
    config = load_config(None)
    assert config.world.max_ticks == 4500
    assert config.world.success_radius_m == 2.0
    assert config.endpoint.startswith("tcp://127.0.0.1")


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("episodes: {robts: 4}", "episodes.robts: unknown key"),
        ("world: {proximity: sonar}", "world.proximity: 'sonar' is not one of 'paper', 'original'"),
        ("episodes: {count: many}", "episodes.count: expected an integer"),
        ("episodes: {count: 0}", "episodes.count must be >= 1"),
        ("policy: genius", "policy: 'genius' is not one of"),
        ("endpoint: tcp://0.0.0.0:5555", "not loopback"),
        ("episodes: {scenario: cylinders}", "episodes.obstacles must be >= 1"),
        ("world: {max_ticks: -1}", "max_ticks must be in"),
        ("- a list", "expected a mapping"),
    ],
)
def test_bad_config_names_the_key(tmp_path, text, named):
    with pytest.raises(ConfigError, match=None) as caught:
        load_config(write(tmp_path, text))
    assert named in str(caught.value)


def test_overrides_are_checked_like_yaml(tmp_path):
    config = load_config(None, {"episodes.robots": 8, "world.goal": "fixed"})
    assert config.episodes.robots == 8 and config.world.goal == "fixed"
    with pytest.raises(ConfigError, match="episodes.nope: unknown key"):
        load_config(None, {"episodes.nope": 1})


@pytest.mark.parametrize(("text", "number"), [("1e-4", 1e-4), ("-2.5E+3", -2500.0), ("3e2", 300.0),
                                             (".5e1", 5.0), ("1.0e-4", 1e-4)])
def test_exponents_read_as_numbers(tmp_path, text, number):
    # PyYAML's YAML 1.1 reads 1e-4 as a string; a config file and --set both read it as a number.
    assert parse_yaml(text) == number
    config = load_config(write(tmp_path, f"policy: dqn\nalgorithm: {{learning_rate: {text}}}"))
    assert config.algorithm["learning_rate"] == number


def test_exponent_lookalikes_stay_strings():
    assert parse_yaml("1e") == "1e" and parse_yaml("e5") == "e5" and parse_yaml("1e-4x") == "1e-4x"


def test_unreadable_and_invalid_yaml(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config"):
        load_config(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(write(tmp_path, "a: [1, 2"))


@pytest.mark.parametrize("path", sorted(ROOT.glob("configs/*.yaml")), ids=lambda p: p.name)
def test_every_shipped_config_loads(path):
    config = load_config(path)
    assert config.name and config.episodes.count >= 1
