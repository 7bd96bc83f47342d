"""A study directory and a search directory keep their own copy of each training config they
train with; a config that extends others is copied merged, so that the copy stands alone."""

import shutil

import pytest
import yaml

from learner.config import CONFIG_EXTENDS, load_config
from protocol.schema import to_dict
from tests.conftest import ROOT
from tether.study.spec import StudyError
from tether.study.store import CONFIGS_DIR, load_resolved, prepare

CHAINED = ROOT / "configs/ddqn-throughput.yaml"
"""A shipped config three files deep: ddqn-throughput, dqn-throughput, dqn, base/paper."""


def study_file(tmp_path, config):
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({
        "name": "tiny", "methods": ["ddqn"],
        "training": {"ddqn": {"config": str(config), "set": {"episodes.count": 2}}},
        "conditions": {"open": {}}, "selection": {"episodes": 1}, "test_episodes": 2,
        "experiments": {"e": {"train": ["2r-open"], "test": [{}]}},
    }))
    return path


def test_a_study_directory_copies_a_chained_config_merged_and_stands_alone(tmp_path):
    prepare(tmp_path / "out", study_file(tmp_path, CHAINED))
    prepare(tmp_path / "out", study_file(tmp_path, CHAINED))  # the same study continues
    moved = tmp_path / "elsewhere"
    shutil.move(tmp_path / "out", moved)
    copy = moved / CONFIGS_DIR / "ddqn.yaml"
    assert CONFIG_EXTENDS not in yaml.safe_load(copy.read_text())
    assert to_dict(load_config(copy)) == to_dict(load_config(CHAINED))
    assert load_resolved(moved).training["ddqn"].config == f"{CONFIGS_DIR}/ddqn.yaml"


def test_a_study_names_the_config_whose_chain_is_broken(tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("extends: nowhere.yaml\npolicy: ddqn")
    with pytest.raises(StudyError, match=r"training\.ddqn\.config: cannot read config \S*nowhere\.yaml"):
        prepare(tmp_path / "out", study_file(tmp_path, broken))


@pytest.mark.processes  # tether.tune.search imports tether.lifetime, which asks ldconfig for libc
def test_a_search_directory_copies_its_base_config_merged(tmp_path):
    pytest.importorskip("optuna")
    from tether.tune.search import BASE_FILE
    from tether.tune.search import prepare as prepare_search

    space, _ = prepare_search(tmp_path / "search", ROOT / "tests/data/tune-tiny.yaml")
    copy = tmp_path / "search" / BASE_FILE
    assert CONFIG_EXTENDS not in yaml.safe_load(copy.read_text())
    assert to_dict(load_config(copy)) == to_dict(load_config(ROOT / space.base))
