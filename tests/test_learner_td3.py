"""TD3 / DDPG: clipped double-Q targets, target smoothing, delayed updates, acting, Polyak."""

import numpy as np
import pytest
import torch

from learner.algorithms import make_algorithm
from learner.networks import hard_update, polyak_update
from learner.replay import Batch
from learner.td3 import TD3Config
from protocol.schema import from_dict

GAMMA = 0.9
PROXIMITY_0 = 7  # an observation index with scale 1


def linear_td3(name: str, **overrides):
    """TD3/DDPG with linear nets: the target actor outputs 0, target critic i reads
    Q_i(s, a) = sign_i · s[7] (critic 1: +s[7], critic 2: -s[7])."""
    algo = make_algorithm(name, {"actor_hidden_sizes": [], "critic_hidden_sizes": [],
                                 "gamma": GAMMA, **overrides}, seed=0, device="cpu")
    with torch.no_grad():
        for p in algo.actor_target.parameters():
            p.zero_()
        for sign, critic in zip((1.0, -1.0), algo.critics_target, strict=False):  # DDPG: 1
            critic.net[0].weight.zero_()
            critic.net[0].bias.zero_()
            critic.net[0].weight[0, PROXIMITY_0] = sign
    return algo


def batch_at(x, terminated=None, truncated=None, rewards=None) -> Batch:
    """Transitions whose next observation has s[7] = x (one row per value)."""
    n = len(x)
    next_obs = torch.zeros(n, 31)
    next_obs[:, PROXIMITY_0] = torch.tensor(x)
    flags = [False] * n
    return Batch(torch.zeros(n, 31), torch.zeros(n, 2),
                 torch.tensor(rewards or [1.0] * n), next_obs,
                 torch.tensor(terminated or flags), torch.tensor(truncated or flags))


def test_td3_target_takes_the_min_of_its_twin_critics():
    algo = linear_td3("td3", target_noise=0.0)
    target = algo.td_target(batch_at([2.0, -3.0]))  # Q1 = x, Q2 = -x
    assert target.tolist() == pytest.approx([1 + GAMMA * -2.0, 1 + GAMMA * -3.0])


def test_ddpg_has_one_critic_and_no_smoothing():
    algo = linear_td3("ddpg")
    assert len(algo.critics) == 1 and len(algo.critics_target) == 1
    assert algo.config.policy_delay == 1 and algo.config.target_noise == 0.0
    target = algo.td_target(batch_at([2.0, -3.0]))
    assert target.tolist() == pytest.approx([1 + GAMMA * 2.0, 1 + GAMMA * -3.0])  # Q1 alone
    next_obs = torch.randn(50, 31)
    assert torch.equal(algo.smoothed_target_actions(next_obs), algo.actor_target(next_obs))


def test_smoothing_noise_is_clipped_and_the_action_stays_in_range():
    algo = make_algorithm("td3", {"actor_hidden_sizes": [], "target_noise": 100.0,
                                  "target_noise_clip": 0.5}, seed=0, device="cpu")
    with torch.no_grad():  # target actor: tanh(0) = 0 everywhere
        for p in algo.actor_target.parameters():
            p.zero_()
    noisy = algo.smoothed_target_actions(torch.zeros(500, 31))
    assert noisy.abs().max().item() <= 0.5 + 1e-7  # σ = 100, yet never beyond the clip
    assert (noisy.abs() == 0.5).float().mean() > 0.99  # the clip, not σ, set the size
    assert (noisy > 0).any() and (noisy < 0).any()
    with torch.no_grad():  # target actor: tanh(1.1) ≈ 0.8, so +0.5 would leave [-1, 1]
        algo.actor_target.net[0].bias.fill_(1.1)
    noisy = algo.smoothed_target_actions(torch.zeros(500, 31))
    mean = np.tanh(1.1)
    assert noisy.max().item() == 1.0 and noisy.min().item() == pytest.approx(mean - 0.5, abs=1e-6)


@pytest.mark.parametrize("name", ["td3", "ddpg"])
def test_truncated_steps_bootstrap_and_terminal_ones_do_not(name):
    flags = dict(terminated=[False, False, True, True], truncated=[False, True, False, True])
    bootstrap = -2.0 if name == "td3" else 2.0  # min(Q1, Q2) = -2 at x = 2; Q1 alone = 2
    paper = linear_td3(name, target_noise=0.0).td_target(batch_at([2.0] * 4, **flags))
    assert paper.tolist() == pytest.approx([1 + GAMMA * bootstrap] * 2 + [1.0, 1.0])
    original = linear_td3(name, target_noise=0.0, terminal_on_timeout=True)
    assert original.td_target(batch_at([2.0] * 4, **flags)).tolist() == pytest.approx(
        [1 + GAMMA * bootstrap, 1.0, 1.0, 1.0])


@pytest.mark.parametrize("name", ["td3", "ddpg"])
def test_reward_scale_multiplies_the_reward_and_not_the_bootstrap(name):
    bootstrap = -2.0 if name == "td3" else 2.0
    target = linear_td3(name, target_noise=0.0, reward_scale=0.1).td_target(
        batch_at([2.0], rewards=[-3.0]))
    assert target.tolist() == pytest.approx([0.1 * -3.0 + GAMMA * bootstrap])
    with pytest.raises(ValueError, match="reward_scale must be positive"):
        TD3Config(reward_scale=0.0)


def snapshot(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def random_batch(rng, n=32) -> Batch:
    """Transitions with random observations and actions, reward 1, none ending."""
    return Batch(torch.from_numpy(rng.normal(size=(n, 31)).astype(np.float32)),
                 torch.from_numpy(rng.uniform(-1, 1, (n, 2)).astype(np.float32)),
                 torch.ones(n), torch.zeros(n, 31), torch.zeros(n, dtype=torch.bool),
                 torch.zeros(n, dtype=torch.bool))


def changed(before, module) -> bool:
    return any(not torch.equal(a, b) for a, b in zip(before, module.parameters(), strict=True))


@pytest.mark.parametrize(("name", "delay"), [("td3", 2), ("ddpg", 1)])
def test_actor_and_targets_move_on_exactly_every_policy_delay_th_critic_step(name, delay):
    algo = make_algorithm(name, {"actor_hidden_sizes": [16], "critic_hidden_sizes": [16],
                                 "learning_rates": "td3"}, seed=0, device="cpu")
    batch = random_batch(np.random.default_rng(0))
    actor_steps = []
    for step in range(1, 9):
        nets = {"actor": algo.actor, "critics": algo.critics, "actor_target": algo.actor_target,
                "critics_target": algo.critics_target}
        before = {key: snapshot(net) for key, net in nets.items()}
        info = algo.update(batch)
        moved = {key: changed(before[key], net) for key, net in nets.items()}
        assert moved["critics"]
        assert moved["actor"] == moved["actor_target"] == moved["critics_target"]
        assert ("actor_loss" in info) == moved["actor"]
        if moved["actor"]:
            actor_steps.append(step)
    assert actor_steps == list(range(delay, 9, delay))
    assert algo.learn_steps == 8


def test_test_time_acting_is_noise_free_and_exploring_stays_in_range():
    algo = make_algorithm("td3", {}, seed=1, device="cpu")
    obs = np.random.default_rng(0).normal(size=(1000, 31)).astype(np.float32)
    greedy = algo.act(obs, explore=False)
    assert greedy.dtype == np.float32 and greedy.shape == (1000, 2)
    with torch.no_grad():
        expected = algo.actor(algo.scale(torch.from_numpy(obs))).numpy()
    np.testing.assert_array_equal(greedy, expected)
    noisy = algo.act(obs, explore=True)
    assert noisy.dtype == np.float32 and np.abs(noisy).max() <= 1.0
    assert np.std(noisy - greedy) == pytest.approx(0.1, rel=0.1)  # σ = 0.1 (few clipped)
    assert algo.exploration() == 0.1


@pytest.mark.parametrize("name", ["td3", "ddpg"])
def test_exploring_is_uniform_until_the_random_action_steps_then_the_actor_with_noise(name):
    algo = make_algorithm(name, {"random_action_steps": 3}, seed=1, device="cpu")
    obs = np.random.default_rng(0).normal(size=(4000, 31)).astype(np.float32)
    greedy = algo.act(obs, explore=False)
    for learn_steps in (0, 2):
        algo.learn_steps = learn_steps
        uniform = algo.act(obs, explore=True)
        assert uniform.dtype == np.float32 and uniform.shape == (4000, 2)
        assert np.abs(uniform).max() <= 1.0
        np.testing.assert_allclose(np.histogram(uniform, bins=4, range=(-1, 1))[0] / uniform.size,
                                   0.25, atol=0.02)  # every quarter of the range alike
    np.testing.assert_array_equal(algo.act(obs, explore=False), greedy)  # testing never is
    algo.learn_steps = 3
    assert np.std(algo.act(obs, explore=True) - greedy) == pytest.approx(0.1, rel=0.1)


def test_random_action_steps_must_not_be_negative():
    with pytest.raises(ValueError, match="random_action_steps must be >= 0, got -1"):
        from_dict(TD3Config, {"random_action_steps": -1})


def test_the_online_actor_acts_greedily_and_nothing_more_is_saved():
    algo = make_algorithm("td3", {}, seed=0, device="cpu")
    assert algo.greedy.network is algo.actor
    assert not algo.greedy.members  # no checkpoint ensemble (greedy_ensemble 1)
    assert "greedy_ensemble" not in algo.state_dict()


def test_action_scale_variant_selects_the_wheel_range():
    paper = make_algorithm("td3", {}, seed=0, device="cpu")
    original = make_algorithm("td3", {"action_scale": "original"}, seed=0, device="cpu")
    ones = np.ones((1, 2), dtype=np.float32)
    np.testing.assert_allclose(paper.space.to_wheel_deltas(ones), [[0.1, 0.1]], rtol=1e-6)
    np.testing.assert_allclose(original.space.to_wheel_deltas(ones), [[1.0, 1.0]])


def test_learning_rate_variants():
    paper = make_algorithm("td3", {}, seed=0, device="cpu")
    td3_paper = make_algorithm("td3", {"learning_rates": "td3"}, seed=0, device="cpu")
    ddpg_paper = make_algorithm("td3", {"learning_rates": "ddpg"}, seed=0, device="cpu")
    pair = make_algorithm("td3", {"learning_rates": [3e-4, 1e-3]}, seed=0, device="cpu")
    lrs = [[o.param_groups[0]["lr"] for o in (a.actor_optimizer, a.critic_optimizer)]
           for a in (paper, td3_paper, ddpg_paper, pair)]
    assert lrs == [[1e-4, 1e-4], [1e-3, 1e-3], [1e-4, 1e-3], [3e-4, 1e-3]]


@pytest.mark.parametrize(("rates", "message"), [
    ("adam", "learning_rates: 'adam' is not one of 'paper', 'td3', 'ddpg'; or expected a list"),
    ([1e-3], "learning_rates: .* or expected 2 values, got 1"),
    ([0.0, 1e-3], r"learning_rates \[actor, critic\] must be positive"),
])
def test_learning_rates_reject_what_is_neither_a_name_nor_a_positive_pair(rates, message):
    with pytest.raises(ValueError, match=message):
        make_algorithm("td3", {"learning_rates": rates}, seed=0, device="cpu")


def test_polyak_and_hard_update():
    source, target = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    expected = [0.995 * t.detach() + 0.005 * s.detach()
                for t, s in zip(target.parameters(), source.parameters(), strict=True)]
    polyak_update(list(target.parameters()), list(source.parameters()), 0.005)
    for p, e in zip(target.parameters(), expected, strict=True):
        torch.testing.assert_close(p.detach(), e)
    hard_update(target, source)
    assert all(torch.equal(t, s) for t, s in zip(target.parameters(), source.parameters(),
                                                  strict=True))
    assert not any(p.grad is not None for p in target.parameters())


def test_config_defaults_are_the_papers():
    assert TD3Config() == TD3Config(gamma=0.99997, batch_size=100, exploration_noise=0.1,
                                    target_noise=0.2, target_noise_clip=0.5, policy_delay=2,
                                    tau=0.005, n_critics=2, actor_hidden_sizes=(400, 300),
                                    critic_hidden_sizes=(400, 300))
    assert from_dict(TD3Config, {"actor_hidden_sizes": [8]}).actor_hidden_sizes == (8,)
    algo = make_algorithm("td3", {}, seed=0, device="cpu")
    sizes = [tuple(p.shape) for p in algo.critics[0].parameters()]
    assert sizes == [(400, 33), (400,), (300, 400), (300,), (1, 300), (1,)]
