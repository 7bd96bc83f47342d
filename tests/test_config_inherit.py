"""Run configs inherit (``extends:``): each file holds what differs from its base, and every
shipped file still resolves to the config it did before the files were split."""

import itertools
import json

import pytest
import yaml

from learner.config import CONFIG_EXTENDS, ConfigError, load_config, read_yaml
from protocol.schema import to_dict
from tests.conftest import ROOT

RUN_CONFIGS = sorted(ROOT.glob("configs/*.yaml"))
RESOLVED = json.loads((ROOT / "tests/data/resolved-configs.json").read_text())
"""Every shipped run config resolved as it was before the split (one file each, no ``extends``);
regenerate it only for a change that means to change what a shipped config trains."""
MAX_SHARED_LINES = 5


def write(tmp_path, name, text):
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def setting_lines(path) -> set[str]:
    """The file's own leaf settings as ``dotted.key: value`` lines, ``extends`` left out."""
    lines = set()

    def walk(prefix, data):
        for key, value in data.items():
            if isinstance(value, dict):
                walk(f"{prefix}{key}.", value)
            elif f"{prefix}{key}" != CONFIG_EXTENDS:
                lines.add(f"{prefix}{key}: {json.dumps(value)}")

    walk("", yaml.safe_load(path.read_text()) or {})
    return lines


@pytest.mark.parametrize("path", RUN_CONFIGS, ids=lambda p: p.name)
def test_every_shipped_config_resolves_as_before(path):
    assert json.loads(json.dumps(to_dict(load_config(path)))) == RESOLVED[path.name]


def test_no_shipped_config_is_missing_from_the_record():
    assert sorted(p.name for p in RUN_CONFIGS) == sorted(RESOLVED)


def test_no_two_run_configs_repeat_more_than_a_few_settings():
    shared = {(a.name, b.name): sorted(setting_lines(a) & setting_lines(b))
              for a, b in itertools.combinations(RUN_CONFIGS, 2)}
    too_many = {pair: lines for pair, lines in shared.items() if len(lines) > MAX_SHARED_LINES}
    assert not too_many


def test_an_overlay_deep_merges_over_its_base_chain(tmp_path):
    write(tmp_path, "base/paper.yaml", "policy: dqn\nepisodes: {count: 10, robots: 2}\n"
                                       "algorithm: {gamma: 0.9, batch_size: 100}")
    write(tmp_path, "mode.yaml", "extends: base/paper.yaml\nepisodes: {count: 20}\n"
                                 "algorithm: {gamma: 0.5}")
    run = write(tmp_path, "run.yaml", "extends: mode.yaml\nname: r\nsims: {envs: 3}")
    config = load_config(run, {"episodes.robots": 3})
    assert (config.name, config.episodes.count, config.episodes.robots, config.sims.envs) == ("r", 20, 3, 3)
    assert config.algorithm == {"gamma": 0.5, "batch_size": 100}
    assert read_yaml(run, "config") == {"extends": "mode.yaml", "name": "r", "sims": {"envs": 3}}


def test_an_overlay_may_set_a_value_its_base_nests_to_none(tmp_path):
    write(tmp_path, "base.yaml", "policy: dqn\ntraining: {stop_when: {validation_success: 0.9}}")
    run = write(tmp_path, "run.yaml", "extends: base.yaml\ntraining: {stop_when: null}")
    assert load_config(run).training.stop_when is None


@pytest.mark.parametrize(("files", "named"), [
    ({"a.yaml": "extends: b.yaml", "b.yaml": "extends: a.yaml"},
     r"a\.yaml extends \S*/b\.yaml extends \S*/a\.yaml: a cycle"),
    ({"a.yaml": "extends: ./a.yaml"}, r"a\.yaml extends \S*/a\.yaml: a cycle"),
    ({"a.yaml": "extends: missing.yaml"}, r"cannot read config \S*/missing\.yaml"),
    ({"a.yaml": "extends: [b.yaml]", "b.yaml": "seed: 1"}, r"a\.yaml: extends: expected one file name"),
    ({"a.yaml": "extends: b.yaml", "b.yaml": "- a list"}, r"b\.yaml: expected a mapping"),
    ({"a.yaml": "extends: b.yaml", "b.yaml": "episodes: {robts: 4}"}, r"episodes\.robts: unknown key"),
])
def test_a_bad_chain_names_the_files(tmp_path, files, named):
    for name, text in files.items():
        write(tmp_path, name, text)
    with pytest.raises(ConfigError, match=named):
        load_config(tmp_path / "a.yaml")
