"""A scenario is one file: tests/corridor_scenario.py, which nothing outside tests/ names, is
played through `tether eval`, ``tether.envs.parallel_env``, a study file and the version-3 wire,
which version 2 cannot carry (docs/scenarios.md). Processes load it as a user's would:
``TETHER_PLUGINS`` names the module and ``PYTHONPATH`` finds it; this process imports it for the
length of one test."""

from __future__ import annotations

import importlib
import json
import os
import sys

import numpy as np
import pytest
import yaml
import zmq
from pettingzoo.test import parallel_api_test

from learner.server import agreed_version
from protocol.codec import ProtocolError, decode, encode
from protocol.messages import Act, Error, Goodbye, Hello, Step, Welcome
from protocol.scenarios import PLUGINS_ENV
from protocol.world import EpisodeSpec, WorldSettings
from sim_server.scenarios.base import unregister
from tests.conftest import ROOT, tether
from tests.fake_learner import FakeLearner
from tests.test_protocol_v2 import documented_reset
from tether.envs import parallel_env

PLUGIN = "tests.corridor_scenario"
WIDTH_M = 2.5
NO_ACTIONS = np.zeros((0, 2), np.float32)


@pytest.fixture
def corridor():
    """The plug-in registered in this process, and forgotten after the test."""
    yield importlib.import_module(PLUGIN)
    unregister("corridor")
    del sys.modules[PLUGIN]


@pytest.fixture
def plugin_env(monkeypatch):
    """Every process this test starts, and theirs, loads the plug-in."""
    monkeypatch.setenv(PLUGINS_ENV, PLUGIN)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))


def corridor_spec() -> EpisodeSpec:
    """An episode in the corridor (built once the plug-in is registered here)."""
    return EpisodeSpec(env=0, seed=5, robots=2, scenario="corridor", params={"width_m": WIDTH_M})


def corridor_walls(walls: np.ndarray) -> np.ndarray:
    """The walls of a Step beyond the four border walls: the corridor's, lower one first."""
    return walls[4:][np.argsort(walls[4:, 1])]


def test_tether_eval_plays_the_corridor_and_refuses_a_width_out_of_range(plugin_env, tmp_path):
    config = tmp_path / "short.yaml"
    config.write_text("world: {max_ticks: 30}\n")
    log = tmp_path / "log"
    ran = tether("eval", "--config", str(config), "--scenario", "corridor", "--scenario-param",
                 f"width_m={WIDTH_M}", "--episodes", "2", "--robots", "2",
                 "--run-dir", str(tmp_path / "eval"), "--record", str(log))
    assert json.loads(ran.stdout)["episodes"] == 2
    info = json.loads(tether("replay", "info", str(log / "messages.tlog")).stdout)
    assert [(e["scenario"], e["ticks"]) for e in info["episodes"]] == [("corridor", 30)] * 2
    assert json.loads(tether("replay", "verify", str(log / "messages.tlog")).stdout)["ok"]

    refused = tether("eval", "--scenario", "corridor", "--scenario-param", "width_m=0.5", check=False)
    assert refused.returncode == 2
    assert "episodes.scenario_params.width_m must be in [1, 8] m, got 0.5" in refused.stderr


def test_parallel_env_builds_the_corridor_from_its_parameter(corridor):
    env = parallel_env("corridor", robots=2, width_m=WIDTH_M, max_ticks=40)
    parallel_api_test(env, num_cycles=40)
    env.reset(seed=3)
    assert env.state()[-1] == pytest.approx(WIDTH_M)
    assert parallel_env("corridor").config.params == corridor.CorridorParams(width_m=3.0)
    with pytest.raises(ValueError, match=r"width_m must be in \[1, 8\] m, got 9"):
        parallel_env("corridor", width_m=9.0)
    with pytest.raises(ValueError, match="wide: unknown parameter of scenario corridor"):
        parallel_env("corridor", wide=2.0)


def test_a_study_trains_and_tests_on_the_corridor(plugin_env, tmp_path):
    study = tmp_path / "corridor.yaml"
    study.write_text(yaml.safe_dump({
        "name": "corridor", "methods": ["ddqn"],
        "training": {"ddqn": {"config": str(ROOT / "configs/ddqn-throughput.yaml"),
                              "set": {"episodes.count": 2}}},
        "conditions": {"corridor": {"scenario": "corridor", "params": {"width_m": 4.0}}},
        "set": {"world.max_ticks": 30, "sims.envs": 2, "training.tensorboard": False,
                "training.checkpoint_every_episodes": 1},
        "selection": {"episodes": 1}, "test_episodes": 2, "test_envs": 2,
        "experiments": {"e": {"train": ["2r-corridor"],
                              "test": [{"scenario": "corridor", "params": {"width_m": WIDTH_M}}]}},
    }))
    listing = tether("study", str(study), "--dry-run").stdout
    assert "ddqn-2r-corridor: train" in listing and "test 2r-corridor-width_m2.5" in listing
    out = tmp_path / "out"
    tether("study", str(study), "--out", str(out), timeout=600)
    trained = yaml.safe_load((out / "cells/ddqn-2r-corridor/run/config.yaml").read_text())["episodes"]
    assert (trained["scenario"], trained["scenario_params"]) == ("corridor", {"width_m": 4.0})
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert [(r["point"], r["scenario"], r["episodes"]) for r in rows] == [
        ("2r-corridor-width_m2.5", "corridor", 2)]


def test_the_v3_wire_carries_the_corridor_and_refuses_what_its_type_refuses(corridor):
    spec = corridor_spec()
    act = Act(seq=1, actions=NO_ACTIONS, resets=(spec,))
    assert decode(encode(act, 3)).resets == (spec,)
    assert decode(encode(act)).resets == (spec,)  # version 1 carries it under "params"
    header = encode(Act(seq=1, actions=NO_ACTIONS), 3)[:-4] + (1).to_bytes(4, "little")
    for params, detail in (
            ({"width_m": 0.5}, "width_m must be in [1, 8] m, got 0.5"),
            ({"width": 2.0}, "width: unknown parameter of scenario corridor (allowed: width_m)"),
            ({"width_m": "wide"}, "width_m: expected a number, got 'wide'")):
        with pytest.raises(ProtocolError) as refused:
            decode(header + documented_reset(5, 0.0, 0, 2, "corridor", params))
        assert (refused.value.code, refused.value.detail) == ("bad_field", f"act.resets[0]: {detail}")
    with pytest.raises(ProtocolError, match=r"scenario: 'maze' is not one of .*'corridor'"):
        decode(header + documented_reset(5, 0.0, 0, 2, "maze", {}))
    with pytest.raises(ProtocolError) as oversized:
        decode(header + documented_reset(5, 0.0, 0, 2, "corridor", {"width_m": 2.0, "x" * 2000: 1}))
    assert oversized.value.code == "too_large"


def test_version_2_cannot_carry_the_corridor(corridor):
    act = Act(seq=1, actions=NO_ACTIONS, resets=(corridor_spec(),))
    with pytest.raises(ProtocolError) as refused:
        encode(act, 2)
    assert refused.value.code == "bad_field"
    assert refused.value.detail.startswith("act.resets[0].scenario: 'corridor' is a plug-in scenario, "
                                           "which needs protocol version 3")


def test_a_corridor_run_serves_the_best_version_that_carries_it(corridor):
    def agreed(*versions: int, scenario: str = "corridor") -> int:
        return agreed_version(Hello(sim_name="s", n_envs=1, pid=1, versions=versions), scenario)

    assert agreed(1, 2, 3) == 3 and agreed(1, 2) == 1 and agreed(1) == 1
    assert agreed(2, scenario="gate") == 2 and agreed(1, 2, scenario="open") == 2
    with pytest.raises(ProtocolError) as refused:
        agreed(2)
    assert refused.value.code == "version" and "needs protocol version 3" in refused.value.detail


def test_the_learner_refuses_a_version_2_only_simulator_a_corridor_run(plugin_env, learner_process):
    learner, endpoint, _ = learner_process("episodes.scenario=corridor", "training.device=cpu",
                                           "training.tensorboard=false", "progress_bar=false")
    dealer = zmq.Context.instance().socket(zmq.DEALER)
    dealer.setsockopt(zmq.LINGER, 0)
    dealer.connect(endpoint)
    try:
        dealer.send(encode(Hello(sim_name="v2-only", n_envs=1, pid=1, versions=(2,))))
        assert dealer.poll(30_000), "the learner did not answer"
        refusal = decode(dealer.recv())
    finally:
        dealer.close(linger=0)
    assert isinstance(refusal, Error) and refusal.code == "version", refusal
    assert refusal.detail == ("hello.versions: [2]: this run's scenario 'corridor' is a plug-in, which "
                              "needs protocol version 3 (or 1); version 2 carries only open, cylinders, gate")


def test_a_simulator_process_serves_the_corridor_over_v3(corridor, plugin_env):
    learner = FakeLearner("--envs", "1")
    try:
        hello = learner.receive()
        assert isinstance(hello, Hello) and 3 in hello.versions
        idle = learner.ask(Welcome(run_id="fake", world=WorldSettings(max_ticks=5), version=3))
        first = learner.ask(encode(Act(seq=idle.seq, actions=NO_ACTIONS, resets=(corridor_spec(),)), 3))
        assert isinstance(first, Step) and first.wall_counts.tolist() == [6]
        lower, upper = corridor_walls(first.walls)
        assert (upper[1] - upper[3]) - (lower[1] + lower[3]) == pytest.approx(WIDTH_M)
        learner.send(Goodbye(reason="done"))
        status, out, err = learner.finish()
        assert status == 0 and "protocol v3" in out, err
    finally:
        learner.close()


def test_a_plugin_that_does_not_import_is_one_line_naming_it(monkeypatch):
    monkeypatch.setenv(PLUGINS_ENV, "no_such_scenarios")
    refused = tether("eval", "--episodes", "1", check=False)
    assert refused.returncode == 2
    assert refused.stderr == (f"tether: {PLUGINS_ENV}: cannot import no_such_scenarios: "
                              "No module named 'no_such_scenarios'\n")
