"""Provenance: the record that traces a number to its code, libraries, machine and config."""

from __future__ import annotations

import subprocess

from learner.provenance import SOURCE_ROOT, config_hash, provenance


def test_the_record_names_commit_versions_machine_and_config():
    record = provenance({"seed": 0, "policy": "dqn"})
    head = subprocess.run(["git", "-C", str(SOURCE_ROOT), "rev-parse", "HEAD"],
                          capture_output=True, text=True, check=True).stdout.strip()
    assert record["code"]["commit"] == head and isinstance(record["code"]["dirty"], bool)
    assert set(record["versions"]) == {"python", "torch", "numpy", "box2d", "pyzmq", "msgpack"}
    assert all(record["versions"].values())
    assert record["machine"]["cores"] >= 1 and record["machine"]["cpu"]
    assert record["config_sha256"] == config_hash({"policy": "dqn", "seed": 0})


def test_the_config_hash_changes_with_any_value():
    assert config_hash({"a": {"b": 1}}) != config_hash({"a": {"b": 2}})
    assert len(config_hash({})) == 64
