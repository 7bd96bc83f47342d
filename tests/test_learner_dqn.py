"""DQN / DDQN: the target each computes, the ε schedule, the target-network copy, acting."""

import numpy as np
import pytest
import torch

from learner.algorithms import make_algorithm
from learner.dqn import DQNConfig
from learner.replay import Batch
from protocol.schema import SchemaError, from_dict

GAMMA = 0.9
PROXIMITY_0 = 7  # an observation index with scale 1: the tiny nets below read only this one
# Q values at the next state, read off obs[7] = 1 by the linear nets below:
ONLINE_Q = [0.0, 5.0, 0, 0, 0, 0, 0, 0, 1.0]  # online argmax: action 1
TARGET_Q = [0.0, 2.0, 0, 0, 0, 0, 0, 0, 7.0]  # target max: 7 at action 8; target at action 1: 2


def linear_dqn(name: str, **overrides):
    """A DQN whose nets are single linear layers Q(s) = W s with a hand-set W."""
    algo = make_algorithm(name, {"hidden_sizes": [], "gamma": GAMMA, **overrides}, seed=0,
                          device="cpu")
    for net, values in ((algo.q, ONLINE_Q), (algo.q_target, TARGET_Q)):
        with torch.no_grad():
            net.net[0].weight.zero_()
            net.net[0].bias.zero_()
            net.net[0].weight[:, PROXIMITY_0] = torch.tensor(values)
    return algo


def one_step_batch(terminated=(False,), truncated=(False,), rewards=(1.0,)) -> Batch:
    n = len(rewards)
    obs = torch.zeros(n, 31)
    obs[:, PROXIMITY_0] = 1.0
    return Batch(obs, torch.zeros(n, dtype=torch.int64), torch.tensor(rewards), obs.clone(),
                 torch.tensor(terminated), torch.tensor(truncated))


def test_dqn_target_is_the_max_of_the_target_net():
    target = linear_dqn("dqn").td_target(one_step_batch())
    assert target.item() == pytest.approx(1.0 + GAMMA * 7.0)  # not the online net's max, 5


def test_ddqn_target_values_the_online_argmax_with_the_target_net():
    target = linear_dqn("ddqn").td_target(one_step_batch())
    assert target.item() == pytest.approx(1.0 + GAMMA * 2.0)  # a' = 1 (online), Q_target = 2


@pytest.mark.parametrize("name", ["dqn", "ddqn"])
def test_truncated_steps_bootstrap_and_terminal_ones_do_not(name):
    flags = dict(terminated=(False, False, True, True), truncated=(False, True, False, True),
                 rewards=(1.0, 1.0, 1.0, 1.0))
    bootstrap = 7.0 if name == "dqn" else 2.0
    paper = linear_dqn(name).td_target(one_step_batch(**flags))
    assert paper.tolist() == pytest.approx([1 + GAMMA * bootstrap] * 2 + [1.0, 1.0])
    original = linear_dqn(name, terminal_on_timeout=True).td_target(one_step_batch(**flags))
    assert original.tolist() == pytest.approx([1 + GAMMA * bootstrap, 1.0, 1.0, 1.0])


@pytest.mark.parametrize("name", ["dqn", "ddqn"])
def test_reward_scale_multiplies_the_reward_and_not_the_bootstrap(name):
    bootstrap = 7.0 if name == "dqn" else 2.0
    target = linear_dqn(name, reward_scale=0.01).td_target(one_step_batch(rewards=(-2.0,)))
    assert target.item() == pytest.approx(0.01 * -2.0 + GAMMA * bootstrap)
    with pytest.raises(SchemaError, match="reward_scale must be positive"):
        from_dict(DQNConfig, {"reward_scale": -1.0})


def test_update_regresses_the_taken_action_toward_the_target():
    algo = linear_dqn("dqn", loss="mse", learning_rate=0.01, batch_size=1, learning_starts=1)
    info = algo.update(one_step_batch())  # Q(s, 0) = 0, target 1 + 0.9 * 7 = 7.3
    assert info["loss"] == pytest.approx(7.3**2)
    assert info["q_mean"] == 0.0
    assert algo.q.net[0].weight[0, PROXIMITY_0].item() > 0.0  # moved toward the target
    assert algo.learn_steps == 1


def test_epsilon_starts_at_1_drops_1e_6_per_learning_step_and_floors_at_0_01():
    algo = make_algorithm("dqn", {"hidden_sizes": [8], "batch_size": 2, "learning_starts": 2},
                          seed=0, device="cpu")
    assert algo.exploration() == 1.0
    batch = one_step_batch(terminated=(False, True), truncated=(False, False), rewards=(0., 1.))
    for _ in range(3):
        info = algo.update(batch)
    assert algo.exploration() == pytest.approx(1.0 - 3e-6, abs=1e-12)
    assert info["epsilon"] == algo.exploration()
    algo.learn_steps = 500_000
    assert algo.exploration() == pytest.approx(0.5)
    for steps in (990_000, 5_000_000):
        algo.learn_steps = steps
        assert algo.exploration() == pytest.approx(0.01)
        assert algo.exploration() >= 0.01


def test_target_net_is_copied_exactly_every_interval():
    algo = make_algorithm("dqn", {"hidden_sizes": [8], "batch_size": 1, "learning_starts": 1,
                                  "target_update_interval": 3, "learning_rate": 0.01},
                          seed=0, device="cpu")
    batch = one_step_batch()

    def same() -> bool:
        return all(torch.equal(a, b) for a, b in
                   zip(algo.q.parameters(), algo.q_target.parameters(), strict=True))

    assert same()
    for step in range(1, 7):
        algo.update(batch)
        assert same() == (step % 3 == 0), step


def test_acting_greedy_is_deterministic_and_exploring_follows_epsilon():
    algo = make_algorithm("dqn", {}, seed=3, device="cpu")
    obs = np.random.default_rng(0).normal(size=(2000, 31)).astype(np.float32)
    greedy = algo.act(obs, explore=False)
    assert greedy.dtype == np.int64 and greedy.shape == (2000,)
    np.testing.assert_array_equal(greedy, algo.act(obs, explore=False))
    explored = algo.act(obs, explore=True)  # ε = 1: uniform over the 9 actions
    assert set(explored.tolist()) == set(range(9))
    assert np.mean(explored == greedy) < 0.25
    algo.learn_steps = 10**7  # ε = 0.01
    assert np.mean(algo.act(obs, explore=True) == greedy) > 0.97


def test_same_seed_same_network_and_same_exploration():
    a, b = (make_algorithm("dqn", {}, seed=5, device="cpu") for _ in range(2))
    c = make_algorithm("dqn", {}, seed=6, device="cpu")
    obs = np.random.default_rng(1).normal(size=(64, 31)).astype(np.float32)
    np.testing.assert_array_equal(a.act(obs, explore=True), b.act(obs, explore=True))
    assert not torch.equal(a.q.net[0].weight, c.q.net[0].weight)


def test_config_loads_from_plain_data_and_refuses_unknown_keys():
    config = from_dict(DQNConfig, {"hidden_sizes": [32, 32], "double": True, "loss": "mse"})
    assert config.hidden_sizes == (32, 32) and config.double
    with pytest.raises(SchemaError, match="epsilon_begin"):
        from_dict(DQNConfig, {"epsilon_begin": 0.5})
    with pytest.raises(SchemaError, match="learning_starts"):
        from_dict(DQNConfig, {"batch_size": 256})
    assert DQNConfig() == DQNConfig(learning_rate=1e-4, gamma=0.99997, batch_size=100,
                                    epsilon_start=1.0, epsilon_end=0.01,
                                    epsilon_decay_per_step=1e-6, target_update_interval=1000,
                                    replay_capacity=1_000_000, hidden_sizes=(64, 128))


