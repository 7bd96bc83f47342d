"""n-step returns: the right rewards, observations and flags, per robot, through the trainer."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from learner.algorithms import make_algorithm
from learner.n_step import NStepReturns, Transitions
from learner.replay import Batch
from protocol.messages import OBS_SIZE
from tests.test_trainer import D, F, R, feed, make_controller, make_step

GAMMA = 0.9


def tick(values, *, terminated=False, truncated=False):
    """One-tick transitions whose observation, action and reward say which tick they are."""
    values = np.asarray(values, np.float32)
    obs = np.repeat(values[:, None], OBS_SIZE, axis=1)
    rows = len(values)
    return Transitions(obs, values.astype(np.int64), values, obs + 1,
                       np.full(rows, terminated), np.full(rows, truncated))


def run(steps, n=3, timeout_is_terminal=False):
    """Feed one robot (env 0, robot 0) the ticks 0 … len(steps) − 1; ``steps`` gives each
    tick's flags. Returns every n-step transition made, in order."""
    returns = NStepReturns(n, GAMMA, timeout_is_terminal)
    made = [returns.add("a", np.array([0]), np.array([0]), tick([t], **flags))
            for t, flags in enumerate(steps)]
    return Transitions.join(made)


def discounted(*rewards):
    return sum(GAMMA**k * r for k, r in enumerate(rewards))


def test_each_transition_carries_n_rewards_and_the_observation_n_ticks_on():
    made = run([{}] * 5)
    assert made.obs[:, 0].tolist() == [0, 1, 2]
    assert made.actions.tolist() == [0, 1, 2]
    assert made.next_obs[:, 0].tolist() == [3, 4, 5]
    np.testing.assert_allclose(made.rewards, [discounted(0, 1, 2), discounted(1, 2, 3),
                                              discounted(2, 3, 4)], rtol=1e-6)
    assert not made.terminated.any() and not made.truncated.any()


def test_a_terminal_state_stores_the_shorter_returns_before_it_too():
    made = run([{}, {}, {}, {"terminated": True}])
    assert made.obs[:, 0].tolist() == [0, 1, 2, 3]  # one transition for every tick
    np.testing.assert_allclose(made.rewards, [discounted(0, 1, 2), discounted(1, 2, 3),
                                              discounted(2, 3), 3.0], rtol=1e-6)
    assert made.terminated.tolist() == [False, True, True, True]
    assert (made.next_obs[1:, 0] == 4).all()


def test_a_time_out_drops_the_returns_it_cuts_short_unless_it_is_terminal():
    cut = run([{}, {}, {"truncated": True}])
    assert cut.obs[:, 0].tolist() == [0] and cut.truncated.tolist() == [True]
    as_terminal = run([{}, {}, {"truncated": True}], timeout_is_terminal=True)
    assert as_terminal.obs[:, 0].tolist() == [0, 1, 2]
    np.testing.assert_allclose(as_terminal.rewards, [discounted(0, 1, 2), discounted(1, 2), 2.0],
                               rtol=1e-6)


def test_a_robot_missing_from_a_step_and_a_new_episode_start_their_windows_again():
    returns = NStepReturns(2, GAMMA, False)
    both = np.array([0, 0]), np.array([0, 1])
    returns.add("a", *both, tick([0, 10]))
    returns.add("a", np.array([0]), np.array([1]), tick([11]))  # robot 0 failed
    made = returns.add("a", *both, tick([2, 12]))
    assert made.obs[:, 0].tolist() == [11]  # robot 0's window began again at tick 2
    made = returns.add("a", *both, tick([3, 13], terminated=True))
    assert sorted(made.obs[:, 0].tolist()) == [2, 3, 12, 13]
    made = returns.add("a", *both, tick([20, 30]))  # the next episode
    assert len(made.obs) == 0


def test_envs_robots_and_simulators_keep_windows_of_their_own():
    returns = NStepReturns(2, GAMMA, False)
    returns.add("a", np.array([0]), np.array([0]), tick([0]))
    returns.add("b", np.array([3]), np.array([5]), tick([100]))  # the grid grows for it
    made_a = returns.add("a", np.array([0]), np.array([0]), tick([1]))
    returns.forget("b")
    made_b = returns.add("b", np.array([3]), np.array([5]), tick([101]))
    assert made_a.obs[:, 0].tolist() == [0] and len(made_b.obs) == 0


def test_n_below_two_is_refused_and_n_step_one_is_the_one_tick_target():
    with pytest.raises(ValueError, match="n >= 2"):
        NStepReturns(1, GAMMA, False)
    with pytest.raises(ValueError, match="n_step must be at least 1"):
        make_algorithm("dqn", {"n_step": 0}, seed=0, device="cpu")


@pytest.mark.parametrize("name", ["dqn", "td3"])
def test_the_target_bootstraps_with_gamma_to_the_n(name):
    one = make_algorithm(name, {"gamma": GAMMA}, seed=0, device="cpu")
    three = make_algorithm(name, {"gamma": GAMMA, "n_step": 3}, seed=0, device="cpu")
    rows = 4
    actions = torch.zeros(rows, dtype=torch.int64) if name == "dqn" else torch.zeros(rows, 2)
    batch = Batch(torch.rand(rows, OBS_SIZE), actions, torch.zeros(rows), torch.rand(rows, OBS_SIZE),
                  torch.zeros(rows, dtype=torch.bool), torch.zeros(rows, dtype=torch.bool))
    torch.manual_seed(0)
    bootstrap_one = one.td_target(batch)
    torch.manual_seed(0)
    torch.testing.assert_close(three.td_target(batch), bootstrap_one * GAMMA**2)


def test_the_trainer_stores_n_step_returns_of_each_robot(tmp_path):
    controller, replay = make_controller(tmp_path, n_step=2, gamma=GAMMA)
    feed(controller, "a", make_step(0, [F, F], [2, 1]))
    feed(controller, "a", make_step(1, [R, R], [2, 1], fill=10.0))
    assert len(replay) == 0  # no window is full yet
    feed(controller, "a", make_step(2, [R, D], [2, 1], terminated=[False, True], fill=20.0))
    # env 0's two robots complete their first 2-tick return; env 1 ends: its window is flushed.
    assert replay.obs[:4, 0].tolist() == [0.0, 1.0, 2.0, 12.0]
    assert replay.next_obs[:4, 0].tolist() == [20.0, 21.0, 22.0, 22.0]
    np.testing.assert_allclose(replay.rewards[:4], [-1.5 - 10 + GAMMA * (-1.5 - 20)] * 3
                               + [-1.5 - 20], rtol=1e-6)
    assert replay.terminated[:4].tolist() == [False, False, True, True]
    controller.forget("a")
    feed(controller, "a", make_step(0, [D], [2], truncated=[True]))
    assert len(replay) == 4
