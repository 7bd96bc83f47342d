"""Every committed result names the clean commit that made it, so that it can be re-run.

A result trained from uncommitted code cannot be reproduced from any commit (the DDQN run of
docs/results.md was); a run directory's provenance.json goes beside its records as
docs/results/NAME-provenance.json, and a model checkpoint carries the same record.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from learner.checkpoint import load_checkpoint

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results"
UNRECORDED_RESULTS = {"ddqn-throughput", "dqn-throughput", "td3-throughput", "ddpg-throughput"}
"""Trained before runs recorded provenance; each says in its provenance file what is known."""
UNRECORDED_MODELS = {"ddqn-open-4.pt", "dqn-open-4.pt", "td3-open-4.pt", "ddpg-open-4.pt"}
SHA = re.compile(r"[0-9a-f]{40}")


def assert_clean_commit(record: dict, what: str) -> None:
    code = record.get("code") or {}
    assert SHA.fullmatch(str(code.get("commit"))), f"{what}: no commit recorded"
    assert code.get("dirty") is False, f"{what}: trained with uncommitted changes"
    known = subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{code['commit']}^{{commit}}"],
                           capture_output=True)
    assert known.returncode == 0 or not (ROOT / ".git").exists(), \
        f"{what}: commit {code['commit']} is not in this repository"


@pytest.mark.parametrize("records", sorted(RESULTS.glob("*-episodes.csv")), ids=lambda p: p.name)
def test_each_committed_result_has_provenance_naming_a_clean_commit(records):
    name = records.name.removesuffix("-episodes.csv")
    path = RESULTS / f"{name}-provenance.json"
    assert path.exists(), f"{records.name}: copy the run's provenance.json to {path.name}"
    record = json.loads(path.read_text())
    if name in UNRECORDED_RESULTS:
        assert record["recorded"] is False and record["note"]
    else:
        assert_clean_commit(record, path.name)


@pytest.mark.parametrize("model", sorted((ROOT / "models").rglob("*.pt")), ids=lambda p: p.name)
def test_each_committed_model_names_a_clean_commit(model):
    if model.name in UNRECORDED_MODELS and model.parent.name == "models":
        return
    assert_clean_commit(load_checkpoint(model).get("provenance") or {}, model.name)
