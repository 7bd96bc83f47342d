"""Integration: train over real processes, checkpoint, select on validation seeds, evaluate."""

from __future__ import annotations

import json

import pytest

from learner.checkpoint import load_checkpoint
from learner.provenance import config_hash
from learner.records import read_events, read_records
from learner.trainer import load_trained
from tests.conftest import tether

FAST = ["--set", "world.max_ticks=60", "--set", "episodes.robots=2",
        "--set", "training.checkpoint_every_episodes=1", "--set", "progress_bar=false"]


@pytest.mark.parametrize("algorithm", ["ddqn", "td3"])
def test_train_checkpoint_select_and_evaluate(tmp_path, algorithm):
    run_dir = tmp_path / "run"
    tether("run", "--config", f"configs/{algorithm}.yaml", "--run-dir", str(run_dir), *FAST,
           "--set", "episodes.count=3", "--set", "sims.envs=2")
    records = read_records(run_dir)
    assert len(records) == 3
    assert records[-1]["learn_steps"] > 0 and records[-1]["loss"] is not None
    checkpoints = sorted((run_dir / "checkpoints").glob("episode-*.pt"))
    assert [c.name for c in checkpoints] == [f"episode-0000{i}.pt" for i in (1, 2, 3)]
    assert load_trained(checkpoints[-1], "cpu").learn_steps == records[-1]["learn_steps"]
    written = [e for e in read_events(run_dir) if e["event"] == "checkpoint"]
    assert [(e["episodes"], e["model"]) for e in written] == [(c, f"episode-0000{c}.pt")
                                                              for c in (1, 2, 3)]
    assert written[0]["time"] <= written[1]["time"] <= written[2]["time"]
    assert (run_dir / "tensorboard").is_dir()
    origin = json.loads((run_dir / "provenance.json").read_text())
    assert origin == load_checkpoint(checkpoints[-1])["provenance"]
    assert origin["config_sha256"] == config_hash(load_checkpoint(checkpoints[-1])["config"])

    choice = json.loads(tether("select", str(run_dir), "--episodes", "2", "--every", "2").stdout)
    assert [t["checkpoint"] for t in choice["tried"]] == ["episode-00001.pt", "episode-00003.pt"]
    assert (run_dir / "best.pt").is_file() and choice["best"]["episodes"] == 2
    newest = json.loads(tether("select", str(run_dir), "--episodes", "1", "--last", "1").stdout)
    assert [t["checkpoint"] for t in newest["tried"]] == ["episode-00003.pt"]

    short = tmp_path / "short.yaml"
    short.write_text("world: {max_ticks: 60}\n")
    summary = json.loads(tether("eval", "--config", str(short), "--checkpoint",
                                str(run_dir / "best.pt"), "--robots", "3", "--episodes", "2",
                                "--run-dir", str(tmp_path / "eval")).stdout)
    assert summary["episodes"] == 2 and summary["mean_ticks"] <= 60
    assert summary["provenance"]["code"] == origin["code"]

    tether("plot", str(run_dir))
    assert (run_dir / "curves.png").read_bytes()[:4] == b"\x89PNG"
