"""The progress reward: the learned rewards gain c·(d − d′); the recorded ones do not."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from learner.algorithms import make_algorithm
from learner.progress_reward import goal_distance
from tests.test_trainer import D, F, R, feed, make_controller, make_step

PER_M = 10.0


def placed(step, cylinder_x):
    """``step`` with env e's cylinder at (cylinder_x[e], 0) and every goal at (4, 3)."""
    envs = len(cylinder_x)
    cylinder = np.zeros((envs, 3), np.float32)
    cylinder[:, 0] = cylinder_x
    return dataclasses.replace(step, cylinder=cylinder, goal=np.tile([4.0, 3.0], (envs, 1)))


def test_the_goal_distance_is_the_cylinders():
    step = placed(make_step(0, [F, F], [1, 1]), [0.0, 4.0])
    np.testing.assert_allclose(goal_distance(step), [5.0, 3.0])


def test_the_trainer_learns_from_the_progress_and_leaves_the_step_as_it_came(tmp_path):
    controller, replay = make_controller(tmp_path, progress_reward_per_m=PER_M)
    feed(controller, "a", placed(make_step(0, [F, F], [2, 1]), [0.0, 4.0]))  # d = 5, 3
    # env 0 came 2 m nearer; env 1 went 2 m away and its episode ended
    last = placed(make_step(1, [R, D], [2, 1], terminated=[False, True], fill=1.0), [4.0, 0.0])
    feed(controller, "a", last)
    assert len(replay) == 3
    paper = -1.5 - 1.0  # make_step's reward
    np.testing.assert_allclose(replay.rewards[:3], [paper + PER_M * 2.0] * 2
                               + [paper - PER_M * 2.0], rtol=1e-6)
    assert (last.reward == paper).all()


def test_without_the_key_the_rewards_are_the_simulators(tmp_path):
    controller, replay = make_controller(tmp_path)
    feed(controller, "a", placed(make_step(0, [F], [1]), [0.0]))
    feed(controller, "a", placed(make_step(1, [R], [1], fill=1.0), [4.0]))
    assert replay.rewards[:1].tolist() == [-2.5]


def test_a_negative_progress_reward_is_refused():
    with pytest.raises(ValueError, match="progress_reward_per_m must be 0"):
        make_algorithm("td3", {"progress_reward_per_m": -1.0}, seed=0, device="cpu")
