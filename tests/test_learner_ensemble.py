"""Greedy actions from a checkpoint ensemble (``algorithm.greedy_ensemble``): what they average,
what they leave alone, and that a model checkpoint carries them."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
import yaml

from examples.ensemble_checkpoints import write_ensembled
from learner.algorithms import make_algorithm
from learner.checkpoint import load_checkpoint
from learner.observation import scale_observations
from learner.replay import ReplayBuffer
from learner.trainer import TrainingController, load_trained
from protocol.messages import OBS_SIZE
from protocol.schema import SchemaError

SMALL = {"dqn": {"hidden_sizes": [8]},
         "td3": {"actor_hidden_sizes": [8], "critic_hidden_sizes": [8]}}
OBS = np.random.default_rng(3).normal(size=(64, OBS_SIZE)).astype(np.float32)


def small(name: str, **settings):
    return make_algorithm(name, {**SMALL[name], "batch_size": 4, "learning_starts": 4, **settings},
                          seed=0, device="cpu")


def greedy_source(algo) -> torch.nn.Module:
    """The network whose copies the ensemble keeps: the Q network, or the (averaged) actor."""
    return algo.q if hasattr(algo, "q") else algo.greedy.network


def perturb(network: torch.nn.Module, seed: int) -> None:
    """Move every weight by a seeded random step, as learning would between checkpoints."""
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for parameter in network.parameters():
            parameter.add_(torch.randn(parameter.shape, generator=generator))


def expected_greedy(name: str, networks: list[torch.nn.Module]) -> np.ndarray:
    """What the greedy actions must be: the argmax of the mean Q, or the mean action."""
    scaled = torch.from_numpy(scale_observations(OBS))
    with torch.no_grad():
        mean = torch.stack([net(scaled) for net in networks]).mean(dim=0)
    return mean.argmax(dim=1).numpy() if name == "dqn" else mean.numpy()


@pytest.mark.parametrize("name", ["dqn", "td3"])
def test_greedy_actions_average_the_live_network_and_the_last_checkpoints(name):
    algo = small(name, greedy_ensemble=3)
    live = greedy_source(algo)
    checkpoints = []
    for seed in range(4):  # four checkpoints: only the last two are remembered
        perturb(live, seed)
        checkpoints.append(copy.deepcopy(live))
        algo.checkpoint_saved()
    perturb(live, 9)
    expected = expected_greedy(name, [live, *checkpoints[-2:]])
    np.testing.assert_allclose(algo.act(OBS, explore=False), expected, rtol=1e-6, atol=1e-6)
    alone = expected_greedy(name, [live])
    assert not np.allclose(expected, alone)  # the ensemble is not the live network here


@pytest.mark.parametrize("name", ["dqn", "td3"])
def test_exploring_actions_and_learning_ignore_the_ensemble(name):
    plain, ensembled = small(name), small(name, greedy_ensemble=4)
    ensembled.checkpoint_saved()
    replay = ReplayBuffer(16, plain.space.action_shape, plain.space.action_dtype)
    rng = np.random.default_rng(0)
    replay.add_batch(OBS[:16], plain.act(OBS[:16], explore=True), rng.normal(size=16), OBS[16:32],
                     np.zeros(16, bool), np.zeros(16, bool))
    ensembled.act(OBS[:16], explore=True)  # keep the two acting rngs in step
    for algo in (plain, ensembled):
        algo.update(replay.sample(4, np.random.default_rng(1)))
    np.testing.assert_array_equal(plain.act(OBS, explore=True), ensembled.act(OBS, explore=True))
    for a, b in zip(greedy_source(plain).parameters(), greedy_source(ensembled).parameters(),
                    strict=True):
        torch.testing.assert_close(a, b, rtol=0.0, atol=0.0)


@pytest.mark.parametrize("name", ["dqn", "td3"])
def test_the_ensemble_survives_a_state_round_trip_and_is_absent_when_off(name):
    algo = small(name, greedy_ensemble=2)
    perturb(greedy_source(algo), 0)
    algo.checkpoint_saved()
    perturb(greedy_source(algo), 1)
    restored = small(name, greedy_ensemble=2)
    restored.load_state_dict(algo.state_dict())
    np.testing.assert_array_equal(restored.act(OBS, explore=False), algo.act(OBS, explore=False))
    assert "greedy_ensemble" in algo.state_dict()
    assert "greedy_ensemble" not in small(name).state_dict()  # files of runs without it unchanged


def test_a_model_checkpoint_acts_on_itself_and_the_checkpoints_before_it(tmp_path):
    settings = {**SMALL["dqn"], "batch_size": 4, "learning_starts": 4, "greedy_ensemble": 3}
    algo = make_algorithm("dqn", settings, seed=0, device="cpu")
    replay = ReplayBuffer(16, algo.space.action_shape, algo.space.action_dtype)
    trainer = TrainingController(algo, replay, name="dqn", seed=0, updates_per_env_tick=1.0,
                                 config_data={"algorithm": settings, "seed": 0})
    saved = []
    for episode in range(3):
        perturb(algo.q, episode)
        saved.append(copy.deepcopy(algo.q))
        trainer.save(tmp_path / f"episode-{episode}.pt")
    loaded = load_trained(tmp_path / "episode-2.pt", "cpu")
    np.testing.assert_array_equal(loaded.act(OBS, explore=False),
                                  expected_greedy("dqn", saved))
    first = load_trained(tmp_path / "episode-0.pt", "cpu")  # nothing before it: itself alone
    np.testing.assert_array_equal(first.act(OBS, explore=False),
                                  expected_greedy("dqn", saved[:1]))


def test_an_ensemble_of_none_is_refused_by_name():
    with pytest.raises(SchemaError, match="greedy_ensemble"):
        make_algorithm("dqn", {"greedy_ensemble": 0})


@pytest.mark.parametrize("name", ["dqn", "td3"])
def test_a_finished_run_given_the_ensemble_afterwards_is_the_run_that_had_it(tmp_path, name):
    """examples/ensemble_checkpoints.py writes what a run with the key would have written."""
    runs = {}
    for size in (1, 3):  # the same weights, saved by trainers without and with the key
        settings = {**SMALL[name], "batch_size": 4, "learning_starts": 4, "greedy_ensemble": size}
        algo = make_algorithm(name, settings, seed=0, device="cpu")
        replay = ReplayBuffer(16, algo.space.action_shape, algo.space.action_dtype)
        trainer = TrainingController(algo, replay, name=name, seed=0,
                                     updates_per_env_tick=1.0,
                                     config_data={"algorithm": settings, "seed": 0})
        run = tmp_path / f"size-{size}"
        for episode in (10, 20, 30, 40):
            perturb(greedy_source(algo), episode)
            trainer.save(run / "checkpoints" / f"episode-{episode:05d}.pt")
        (run / "config.yaml").write_text(yaml.safe_dump({"policy": name, "algorithm": settings}))
        runs[size] = run
    written = write_ensembled(runs[1], tmp_path / "given", 3)
    assert [p.name for p in written] == [f"episode-{e:05d}.pt" for e in (10, 20, 30, 40)]
    for path in written:
        given = load_checkpoint(path)["algorithm"]
        trained = load_checkpoint(runs[3] / "checkpoints" / path.name)["algorithm"]
        assert len(given["greedy_ensemble"]) == len(trained["greedy_ensemble"])
        for a, b in zip(given["greedy_ensemble"], trained["greedy_ensemble"], strict=True):
            assert all(torch.equal(a[name], b[name]) for name in a)
    config = yaml.safe_load((tmp_path / "given" / "config.yaml").read_text())
    assert config["algorithm"]["greedy_ensemble"] == 3
